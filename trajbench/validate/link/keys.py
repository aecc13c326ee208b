"""The link's shared HMAC key: from a key file or an environment variable, never the command line.

A key is at least :data:`MIN_KEY_BYTES` bytes written as hexadecimal. A key file holds it on its
first line that is neither empty nor a ``#`` comment; :func:`write_key_file` creates one with
:data:`KEY_BYTES` random bytes and mode 0600. The environment variable :data:`KEY_ENV` holds the
same hexadecimal text. A command-line option would put the key in the process list
(``/proc/PID/cmdline``, ``ps``) for every user of the machine to read, so there is none. A key
of one repeated byte (all zero, say) is refused: it is a placeholder, not a secret.

A key file that group or others can read is used, with a warning logged on the
``trajbench.validate.link.keys`` logger (one line; the ``trajbench robot`` commands print it as
``trajbench: warning: ...``).
"""

from __future__ import annotations

import logging
import os
import secrets
import stat
from pathlib import Path

from trajbench.errors import InputError

log = logging.getLogger(__name__)

KEY_ENV = "TRAJBENCH_LINK_KEY"
"""Environment variable that holds the key (hexadecimal) when no key file is given."""

KEY_BYTES = 32
"""Length of a generated key [bytes] (256 bits, the HMAC-SHA256 block's natural key size)."""

MIN_KEY_BYTES = 16
"""Shortest key accepted [bytes] (128 bits)."""


def parse_key(text: str, *, source: str) -> bytes:
    """The key bytes from hexadecimal text (surrounding whitespace ignored).

    Args:
        text: the hexadecimal key.
        source: where the text came from, for error messages (a file or ``$TRAJBENCH_LINK_KEY``).

    Raises:
        InputError: not hexadecimal, or shorter than :data:`MIN_KEY_BYTES` bytes.
    """
    hex_text = "".join(text.split())
    try:
        key = bytes.fromhex(hex_text)
    except ValueError:
        raise InputError(
            "the link key must be hexadecimal (e.g. 64 hex digits from `trajbench robot keygen`)",
            source=source,
            field="key",
        ) from None
    return check_key(key, source=source)


def check_key(key: bytes, *, source: str | None = None) -> bytes:
    """``key`` when it can serve as the link's HMAC key.

    Args:
        key: the key bytes.
        source: where the key came from, for error messages.

    Raises:
        InputError: shorter than :data:`MIN_KEY_BYTES` bytes, or one byte repeated (an all-zero
            key is a placeholder that anyone could guess).
    """
    if len(key) < MIN_KEY_BYTES:
        raise InputError(
            f"the link key has {len(key)} bytes; at least {MIN_KEY_BYTES} "
            f"({2 * MIN_KEY_BYTES} hex digits) are needed, {KEY_BYTES} recommended",
            source=source,
            field="key",
        )
    if len(set(key)) == 1:
        what = "all-zero" if key[0] == 0 else f"one repeated byte (0x{key[0]:02x})"
        raise InputError(
            f"the link key is {what}, which anyone can guess; make a random one with "
            "`trajbench robot keygen FILE`",
            source=source,
            field="key",
        )
    return key


def read_key_file(path: str | Path) -> bytes:
    """The key from a key file (first line that is neither empty nor a ``#`` comment).

    Logs a warning when group or others can read or write the file (``chmod 600`` it).

    Raises:
        InputError: the file is missing, unreadable, empty or holds no valid key.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
        mode = path.stat().st_mode
    except FileNotFoundError:
        raise InputError("key file not found", source=str(path), field="key-file") from None
    except (OSError, UnicodeDecodeError) as exc:
        reason = getattr(exc, "strerror", None) or exc
        raise InputError(f"cannot read the key file: {reason}", source=str(path)) from None
    if mode & (stat.S_IRWXG | stat.S_IRWXO):
        log.warning("key file %s is readable by group or others; run: chmod 600 %s", path, path)
    lines = [ln.strip() for ln in text.splitlines()]
    keys = [ln for ln in lines if ln and not ln.startswith("#")]
    if not keys:
        raise InputError("the key file holds no key", source=str(path), field="key")
    return parse_key(keys[0], source=str(path))


def load_key(key_file: str | None) -> bytes:
    """The shared key: from ``key_file`` when given, else from ``$TRAJBENCH_LINK_KEY``.

    Args:
        key_file: path of a key file, or None to use the environment variable.

    Raises:
        InputError: neither a key file nor the variable is given, or the key is invalid.
    """
    if key_file is not None:
        return read_key_file(key_file)
    text = os.environ.get(KEY_ENV)
    if text is None or not text.strip():
        raise InputError(
            f"no link key: pass --key-file FILE or set {KEY_ENV} to the key in hex "
            "(create a key file with `trajbench robot keygen FILE`)",
            field="key",
        )
    return parse_key(text, source=f"${KEY_ENV}")


def generate_key() -> bytes:
    """:data:`KEY_BYTES` bytes from the operating system's secure random generator."""
    return secrets.token_bytes(KEY_BYTES)


def write_key_file(path: str | Path, key: bytes | None = None) -> Path:
    """Write a new key file with mode 0600 (a fresh random key unless ``key`` is given).

    Raises:
        InputError: no file name, the file exists already (a key is never overwritten), or it
            cannot be created (missing folder, read-only, not a folder).
    """
    if not str(path).strip():
        raise InputError("the key file needs a name, e.g. link.key", field="key-file")
    path = Path(path)
    key = check_key(generate_key() if key is None else key)
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        raise InputError(
            "the key file exists; remove it first to replace the key", source=str(path)
        ) from None
    except OSError as exc:
        raise InputError(
            f"cannot create the key file: {exc.strerror or exc}", source=str(path)
        ) from None
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.write("# trajbench robot-link key (HMAC-SHA256); keep it secret, mode 0600\n")
        f.write(key.hex() + "\n")
    return path
