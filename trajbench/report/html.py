"""The self-contained HTML report: inline CSS, figures embedded as base64 SVG (a MuJoCo render as
its PNG), no scripts and no external URL; each figure links its files, written beside the report
in the formats asked for (SVG by default; PDF and PNG on request)."""

from __future__ import annotations

import base64
import re
from collections.abc import Iterable, Sequence
from html import escape

from trajbench.experiment import ExperimentConfig
from trajbench.report.content import ReportContent
from trajbench.report.explorer import EXPLORER_NAME
from trajbench.report.figures import SUBJECT_GROUP, AbsentFigure, FigureImage, ReportFigure
from trajbench.report.formats import DEFAULT_FORMATS
from trajbench.report.paper import PAPER_CITATION
from trajbench.report.tables import Table

FIGURE_FOLDER = "figures"
"""The folder beside ``report.html`` that holds every figure's files."""

CSS = """
body { font-family: system-ui, -apple-system, 'Segoe UI', sans-serif; margin: 1.5em auto;
       max-width: 1220px; padding: 0 1em; color: #1b1b1b; line-height: 1.4; }
h1 { font-size: 1.5em; }
h2 { border-bottom: 1px solid #ccc; padding-bottom: .2em; margin-top: 2em; }
h3 { font-size: 1.05em; margin-bottom: .3em; }
table { border-collapse: collapse; margin: .4em 0; font-size: .82em; max-width: 100%; }
th, td { border: 1px solid #d0d0d0; padding: .2em .4em; text-align: left; vertical-align: top;
         overflow-wrap: break-word; }
th { background: #f1f3f5; text-align: center; } td.num { text-align: right; }
tr.paper td { background: #fff8e1; font-style: italic; }
tr.held td:last-child { background: #d8f5dc; font-weight: bold; }
tr.not-held td:last-child { background: #fbdcdc; font-weight: bold; }
tr.undecided td:last-child { background: #fff1cc; font-weight: bold; }
tr.not-measured td:last-child { background: #eeeeee; }
p.note { font-size: .85em; color: #555; max-width: 75em; margin-top: .2em; }
figure { margin: 1em 0; } figure img { max-width: 100%; height: auto; border: 1px solid #e3e3e3; }
figcaption { font-size: .85em; color: #444; }
.absent { color: #777; font-style: italic; }
p.banner { background: #fff1cc; border-left: 4px solid #d9a400; padding: .4em .6em; }
table.kv td { text-align: left; }
details { margin: .6em 0; } summary { cursor: pointer; font-weight: 600; }
pre { background: #f6f8fa; padding: .8em; white-space: pre-wrap; overflow-wrap: anywhere;
      font-size: .8em; }
"""


NUMERIC = re.compile(r"^[-+–]?(\d|\.\d|\[)|^–$|^n/a$|^<[0 ]")
"""Cells laid out as numbers (right-aligned)."""

FOLD_ROWS = 12
"""Tables with more rows than this are folded (``<details>``) when the section allows it."""


def _cell(text: str) -> str:
    cls = ' class="num"' if NUMERIC.match(text) else ""
    return f"<td{cls}>{escape(text)}</td>"


def table_html(table: Table, *, kv: bool = False, fold: bool = False) -> str:
    """A table with its title (h3) and note; ``fold``: inside ``<details>`` when it is long."""
    head = "".join(f"<th>{escape(c)}</th>" for c in table.columns)
    classes = table.row_classes or ("",) * len(table.rows)
    body = "".join(
        f'<tr class="{escape(cls)}">' + "".join(_cell(c) for c in row) + "</tr>"
        for row, cls in zip(table.rows, classes, strict=True)
    )
    attrs = f' id="{escape(table.id)}"' if table.id else ""
    cls = ' class="kv"' if kv else ""
    grid = f"<table{attrs}{cls}><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>\n"
    if fold and len(table.rows) > FOLD_ROWS:
        grid = f"<details><summary>{len(table.rows)} rows</summary>\n{grid}</details>\n"
    out = f"<h3>{escape(table.title)}</h3>\n{grid}"
    if table.note:
        out += f'<p class="note">{escape(table.note)}</p>\n'
    return out


def figure_files(fig: FigureImage, formats: Sequence[str] = DEFAULT_FORMATS) -> list[str]:
    """The relative paths of a figure's files in the formats asked for
    (``figures/fig-angles.svg``, ...)."""
    return [f"{FIGURE_FOLDER}/{fig.id}.{fmt}" for fmt in formats] if fig.has_files else []


def figure_html(fig: ReportFigure, formats: Sequence[str] = DEFAULT_FORMATS) -> str:
    """An embedded figure with links to its files, or a note saying why it is absent."""
    if isinstance(fig, AbsentFigure):
        return (
            f'<p class="absent" id="{escape(fig.id)}-absent">{escape(fig.title)}:'
            f" not available ({escape(fig.reason)}).</p>\n"
        )
    data = base64.b64encode(fig.image).decode("ascii")
    links = " · ".join(
        f'<a href="{escape(path)}">{escape(path.rsplit(".", 1)[1].upper())}</a>'
        for path in figure_files(fig, formats)
    )
    return (
        f'<figure id="{escape(fig.id)}"><img alt="{escape(fig.title)}"'
        f' src="data:{fig.mime_type};base64,{data}">'
        f"<figcaption><b>{escape(fig.title)}.</b> {escape(fig.caption)}"
        f"{' Files: ' + links + '.' if links else ''}</figcaption></figure>\n"
    )


def _figures(
    content: ReportContent, prefixes: Iterable[str], formats: Sequence[str], group: str = ""
) -> str:
    prefixes = tuple(prefixes)
    return "".join(
        figure_html(f, formats)
        for f in content.figures
        if f.id.startswith(prefixes) and getattr(f, "group", "") == group
    )


def drawn_figure_ids(content: ReportContent) -> list[str]:
    """Ids of the figures the report embeds."""
    return [f.id for f in content.figures if isinstance(f, FigureImage)]


def _subjects(content: ReportContent, formats: Sequence[str]) -> str:
    body = _figures(content, ["fig-subject-"], formats, SUBJECT_GROUP)
    if not body:
        return ""
    n = sum(getattr(f, "group", "") == SUBJECT_GROUP for f in content.figures)
    return (
        f'<details id="subjects"><summary>Per subject ({n} figures)</summary>\n{body}</details>\n'
    )


def _banners(content: ReportContent) -> str:
    return "".join(f'<p class="banner">{escape(b)}</p>\n' for b in content.banners)


def _claims(content: ReportContent) -> str:
    """The claims check section, or nothing when no ``ppo`` run exists."""
    if content.claims_table is None or content.claims_rules is None:
        return ""
    return "".join([
        '<section id="claims"><h2>Claims check</h2>\n',
        f'<p id="claims-summary">{escape(content.claims_summary)}</p>\n',
        table_html(content.claims_table),
        table_html(content.claims_rules),
        *(table_html(t, fold=True) for t in content.claims_detail),
        "</section>",
    ])  # fmt: skip


def render_html(content: ReportContent, formats: Sequence[str] = DEFAULT_FORMATS) -> str:
    """The whole report as one HTML document; each figure links its files in ``formats``."""
    data = content.data
    config = ExperimentConfig.from_dict(data.experiment["config"])
    planners = ", ".join(data.labels) or "none"
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        '<meta name="viewport" content="width=device-width, initial-scale=1">',
        '<link rel="icon" href="data:,">',  # no favicon request: the page needs nothing else
        f"<title>{escape(content.title)}</title><style>{CSS}</style></head>",
        f'<body data-figures="{escape(" ".join(drawn_figure_ids(content)))}"'
        f' data-units="{escape(content.units)}">',
        f"<h1>{escape(content.title)}</h1>",
        f"<p>Dataset <b>{escape(config.dataset)}</b>, {len(data.trials)} trials,"
        f" {len(data.runs)} runs; planners: {escape(planners)}. Units: {escape(content.units)}."
        f" Compared against: {escape(PAPER_CITATION)}.</p>",
        f'<p id="explorer-link">Every trial, planner and joint interactively (derivatives, a stick'
        f' arm): <a href="{EXPLORER_NAME}">{EXPLORER_NAME}</a>, written beside this report.</p>',
        f'<p id="run-set">{escape(content.run_set.describe())}</p>',
        _banners(content),
        _claims(content),
        '<section id="runs"><h2>Runs</h2>',
        table_html(content.runs),
        "</section>",
        '<section id="sd"><h2>Standard deviations per joint (paper Tables 2/3)</h2>',
        *(table_html(t) for t in content.sd_tables),
        _figures(content, ["fig-sd"], formats),
        "</section>",
        '<section id="paired"><h2>Paired statistics against the baseline</h2>',
        _figures(content, ["fig-change"], formats),
        *(table_html(t) for t in content.paired_tables),
        "</section>",
        '<section id="motion"><h2>Motion across trials (paper Figs. 9–11)</h2>',
        _figures(content, ["fig-angles", "fig-velocity", "fig-acceleration", "fig-jerk"], formats),
        _subjects(content, formats),
        "</section>",
        '<section id="quality"><h2>Tracking, smoothness and jerk cost</h2>',
        *(table_html(t) for t in content.quality),
        "</section>",
        '<section id="ablation"><h2>Reward ablation (paper Table 4)</h2>',
        table_html(content.ablation)
        if content.ablation
        else '<p class="absent">No ablation runs in this experiment'
        " (<code>trajbench run --planners ppo --ablation</code>).</p>",
        table_html(content.table4) if content.table4 else "",
        "</section>",
        '<section id="training"><h2>PPO training (paper Fig. 8)</h2>',
        _figures(content, ["fig-reward", "fig-progress"], formats),
        "</section>",
        '<section id="validation"><h2>Executed motion (paper Figs. 14/15)</h2>',
        _figures(content, ["fig-tracking", "fig-myoarm"], formats),
        *(table_html(t, fold=True) for t in content.execution),
        _figures(content, ["fig-render"], formats),
        "</section>",
        '<section id="failures"><h2>Failures and excluded runs</h2>',
        table_html(content.failures),
        table_html(content.absent_ratios),
        *(table_html(t, fold=True) for t in content.excluded),
        "</section>",
        '<section id="provenance"><h2>Provenance</h2>',
        table_html(content.provenance, kv=True),
        table_html(content.versions, kv=True),
        "<h3>Config</h3>",
        f'<pre id="config">{escape(content.config_json)}</pre>',
        "</section>",
        "</body></html>",
    ]
    return "\n".join(parts) + "\n"
