"""``trajbench data angles``: joint angles from a marker file (registered in trajbench.cli)."""

from __future__ import annotations

from pathlib import Path

import click

from trajbench.cli_support import check_output, handle_errors

from .defaults import DEFAULT_CUTOFF_HZ, DEFAULT_MAX_GAP_FRAMES, DEFAULT_ORDER


@click.group(name="data")
def data() -> None:
    """Turn recordings into joint-angle tables."""


@data.command(name="angles")
@click.argument("markers", type=click.Path(dir_okay=False))
@click.option(
    "--markerset",
    required=True,
    help="Marker-set TOML file, or a bundled name (ue_adl).",
)
@click.option(
    "--static",
    type=click.Path(dir_okay=False),
    default=None,
    help="The subject's static calibration trial: the zero posture and the landmarks (needed).",
)
@click.option(
    "--out",
    type=click.Path(dir_okay=False),
    required=True,
    help="Output table (.csv or .xlsx): time [s] and the four joints [deg].",
)
@click.option(
    "--side",
    type=click.Choice(["R", "L"]),
    default=None,
    help="Arm (default: the one whose fingertip moves, else the marker set's).",
)
@click.option(
    "--cutoff", type=float, default=DEFAULT_CUTOFF_HZ, show_default=True, help="Low-pass [Hz]."
)
@click.option(
    "--order",
    type=int,
    default=DEFAULT_ORDER,
    show_default=True,
    help="Butterworth design order (per pass; filtfilt doubles it).",
)
@click.option(
    "--max-gap",
    type=int,
    default=DEFAULT_MAX_GAP_FRAMES,
    show_default=True,
    help="Longest gap filled by cubic spline [frames].",
)
@click.option(
    "--offsets/--no-offsets",
    default=True,
    show_default=True,
    help="Add the marker set's output offsets.",
)
@click.option(
    "--trim",
    type=float,
    default=None,
    help="Keep movement onset to offset: PERCENT of the peak fingertip speed (UE-ADL: 3).",
)
@click.option(
    "--compare",
    type=click.Path(dir_okay=False, exists=True),
    default=None,
    help="A published UE-ADL angle file of the same trial: print the agreement, warn below "
    "the targets.",
)
@handle_errors
def angles(
    markers: str,
    markerset: str,
    static: str | None,
    out: str,
    side: str | None,
    cutoff: float,
    order: int,
    max_gap: int,
    offsets: bool,
    compare: str | None,
    trim: float | None,
) -> None:
    """Joint angles J1-J4 from a marker file (C3D, TRC or Vicon CSV).

    Prints the gaps, the cluster residuals, the segment-length drifts and (with --compare) the
    agreement; findings above their bounds are printed as warnings on stderr. A trial that
    cannot be used exits with code 2 and writes nothing.
    """
    from trajbench.data.table import check_table_output, write_table

    check_table_output(check_output(out))  # refused before the markers are read
    from .agreement import compare_with_published
    from .pipeline import angles_from_files, trim_to_movement
    from .summary import describe, warnings

    result = angles_from_files(
        markers,
        markerset,
        static,
        side=side,
        cutoff=cutoff,
        order=order,
        max_gap=max_gap,
        apply_offsets=offsets,
    )
    comparison = compare_with_published(result, compare) if compare else None
    if trim is not None:
        result = trim_to_movement(result, trim / 100.0)
    write_table(result.series, out, units="deg")
    click.echo(f"low-pass {cutoff:g} Hz (order {order}, zero lag)")
    for line in describe(result, comparison):
        click.echo(line)
    for line in warnings(result, comparison):
        click.echo(line, err=True)
    click.echo(f"wrote {Path(out)}")
