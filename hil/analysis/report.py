"""``hil report PATH [PATH ...] [--out DIR]``: runs, sets of runs and campaigns, in one report.

Each PATH is a run folder (``config.toml`` + a trace, ``hil.analysis.run_folder``) or a
campaign folder (``results.parquet``, ``hil.analysis.campaign_report``). The engine knows no
scenario. For the runs it writes:

- a runs table: each run's unique name (run id + law + the settings that differ between the
  runs, ``hil.analysis.labels``), plant, clock, exit reason, traced vs configured length, the
  law's compute time;
- per tracked signal one figure: reference vs output, error, command, with units
  (``hil.analysis.plots``);
- the tracking metrics per run and signal, with units: max |e|, RMS, IAE, and per step found in
  the reference its settling time (2 % band) and overshoot (``hil.analysis.tracking``);
- for runs a report extension recognises (``hil.analysis.extension``, entry-point group
  ``hil.reports``): its comparison rows ``paper`` | ``ref_impl`` | ``hil`` with the tolerance and
  a pass / FAIL mark, and its own figures.

For a campaign: its table, each metric against each swept parameter (histograms for a
Monte-Carlo design), and the extensions' rows and figures of the case runs they recognise.

A value the run cannot give — a time window longer than the run, an instant past its end — is
``n/a``, never a clipped window or the last sample. All runs of one report are of one plant.

Output, into ``--out`` (default: a new ``reports/<date>-<time>/`` in the working directory;
never a run folder): ``report.md``, ``report.html`` (the same content, plain HTML, the PNGs
inline), ``report.csv`` (the comparison rows), ``metrics.csv`` (the tracking metrics, full
precision) and the PNGs. Nothing is written into, or changed in, a run folder.
"""

from __future__ import annotations

import csv
import datetime as _dt
import math
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

from hil.analysis import campaign_report as cr
from hil.analysis.document import Document
from hil.analysis.extension import ComparisonRow, ReportExtension, RunData, report_extensions
from hil.analysis.labels import assign_legends, short_keys
from hil.analysis.metrics import trace_end_s
from hil.analysis.plots import signal_figures
from hil.analysis.run_folder import load_run
from hil.analysis.tolerance import FAIL, NOT_AVAILABLE, PASS
from hil.analysis.tracking import run_metrics
from hil.errors import ReportError

#: the comparison table's columns, in the order of report.md and report.csv
COLUMNS = ("metric", "unit", "signal", "run", "case", "paper", "ref_impl", "hil", "tolerance", "verdict")
LEGEND = ("Columns: *paper* = what the source paper prints or claims; *ref_impl* = the value of the "
          "independent reference implementation of the scenario (documented in docs/models/), which "
          "*hil* is accepted within *tolerance* of (*verdict*: pass / FAIL); *hil* = this run through the rig; "
          "*case* = the run's case in the published results.")
NA_NOTE = ("`n/a`: the run cannot give this value — a time window that reaches past the end of its trace, "
           "an instant after it, or a step whose response the trace does not cover; windows are never "
           "clipped to the run.")
#: the per-signal figures overlay at most this many runs (a campaign's runs are plotted per metric)
MAX_OVERLAY_RUNS = 12


def fmt(x: float | str | None) -> str:
    """A table cell: 3–4 significant digits, words as given, "—" for not given, "n/a" for NaN."""
    if x is None:
        return "—"
    if isinstance(x, str):
        return x
    if not math.isfinite(x):
        return "n/a"
    if x != 0 and (abs(x) < 1e-3 or abs(x) >= 1e4):
        return f"{x:.2e}"
    return f"{x:.4g}" if abs(x) < 1 else f"{x:.3g}" if abs(x) < 100 else f"{x:.0f}"


def row_cells(row: ComparisonRow) -> list[str]:
    """The cells of one comparison row, in ``COLUMNS`` order."""
    return [row.metric, row.unit, row.signal, row.run, row.case, fmt(row.paper), fmt(row.ref_impl), fmt(row.hil),
            row.tolerance_text, row.verdict]


def _csv_value(x: float | str | None) -> str:
    if isinstance(x, float):
        return repr(x) if math.isfinite(x) else "nan"
    return fmt(x)


def check_one_plant(runs: Sequence[RunData]) -> None:
    """``ReportError`` naming each run folder and its plant when the runs are of different plants."""
    plants = {r.plant for r in runs}
    if len(plants) > 1:
        listing = "; ".join(f"{r.run_dir / 'config.toml'}: {r.plant}" for r in runs)
        raise ReportError(f"runs of different plants ({', '.join(sorted(plants))}) cannot share one report: "
                          f"{listing}; report each plant's runs separately")


def assign(runs: Sequence[RunData], extensions: Sequence[ReportExtension]) -> dict[str, list[RunData]]:
    """Runs per extension name (first recognising extension wins), each run labelled by it."""
    groups: dict[str, list[RunData]] = {}
    for run in runs:
        ext = next((e for e in extensions if e.recognises(run)), None)
        if ext is None:
            continue
        run.label = ext.label(run)
        groups.setdefault(ext.name, []).append(run)
    return groups


def runs_table(runs: Sequence[RunData], diffs: Sequence[dict]) -> tuple[list[str], list[list[str]]]:
    """One row per run: its name, folder, law, plant, clock, exit, length, differences, compute time."""
    header = ["run", "folder", "law", "plant", "clock", "exit", "traced / configured [s]", "differs in",
              "compute p50 / p99 [µs]", "p99 / period"]
    names = short_keys(sorted({k for d in diffs for k in d}))
    rows = []
    for r, diff in zip(runs, diffs, strict=True):
        # several controllers: the slowest one's (each has its period to itself)
        stats = [c.get("stats", {}).get("compute_us", {})
                 for c in r.summary.get("controllers", [r.summary.get("controller", {})])]
        period_us = float(r.config.get("controller", {}).get("period_s", 0.0)) * 1e6
        p50 = max((s.get("p50", float("nan")) for s in stats), default=float("nan"))
        p99 = max((s.get("p99", float("nan")) for s in stats), default=float("nan"))
        rows.append([r.legend, str(r.run_dir), r.law, r.plant,
                     str(r.summary.get("clock", r.config.get("clock", {}).get("mode", ""))),
                     str(r.summary.get("exit_reason", "no summary.json")),
                     f"{fmt(trace_end_s(r.t_s) - float(r.t_s[0]))} / {fmt(r.duration_s)}",
                     ", ".join(f"{names[k]}={v!r}" if isinstance(v, str) else f"{names[k]}={v}"
                               for k, v in diff.items()) or "—",
                     f"{fmt(p50)} / {fmt(p99)}",
                     f"{p99 / period_us:.0%}" if period_us and math.isfinite(p99) else "n/a"])
    return header, rows


def metrics_tables(runs: Sequence[RunData]) -> tuple[tuple[list[str], list[list[str]]],
                                                     tuple[list[str], list[list[str]]], list[list[str]]]:
    """The whole-run table, the per-step table and the rows of metrics.csv."""
    head = ["run", "signal", "unit", "max |e|", "RMS e", "IAE [unit·s]", "steps", "longest settling [s]",
            "largest overshoot [%]"]
    step_head = ["run", "signal", "step at [s]", "from → to", "unit", "settling time (2 %) [s]", "overshoot [%]"]
    rows, step_rows = [], []
    csv_rows = [["run", "run_dir", "signal", "step_t_s", "metric", "value", "unit"]]
    for r in runs:
        for sm in run_metrics(r):
            unit = sm.unit or "?"
            settle = [s.settling_s for s in sm.steps]
            over = [s.overshoot_pct for s in sm.steps]
            rows.append([r.legend, sm.signal, unit, fmt(sm.max_abs), fmt(sm.rms), fmt(sm.iae), str(len(sm.steps)),
                         _worst(settle), _worst(over)])
            for name, value, u in (("max_abs_e", sm.max_abs, sm.unit), ("rms_e", sm.rms, sm.unit),
                                   ("iae", sm.iae, f"{sm.unit}·s" if sm.unit else "")):
                csv_rows.append([r.legend, str(r.run_dir), sm.signal, "", name, _csv_value(value), u])
            for s in sm.steps:
                step_rows.append([r.legend, sm.signal, fmt(s.step.t_s), f"{fmt(s.step.y_from)} → {fmt(s.step.y_to)}",
                                  unit, fmt(s.settling_s), fmt(s.overshoot_pct)])
                csv_rows.append([r.legend, str(r.run_dir), sm.signal, repr(s.step.t_s), "settling_s",
                                 _csv_value(s.settling_s), "s"])
                csv_rows.append([r.legend, str(r.run_dir), sm.signal, repr(s.step.t_s), "overshoot_pct",
                                 _csv_value(s.overshoot_pct), "%"])
    return (head, rows), (step_head, step_rows), csv_rows


def _worst(values: list[float]) -> str:
    """The largest of per-step values; ``n/a`` if any step has none; ``—`` without steps."""
    if not values:
        return "—"
    if any(not math.isfinite(v) for v in values):
        return "n/a"
    return fmt(max(values))


def verdict_counts(rows: Sequence[ComparisonRow]) -> str:
    verdicts = [r.verdict for r in rows]
    judged = sum(v in (PASS, FAIL) for v in verdicts)
    text = f"{judged} rows judged against ref_impl: {verdicts.count(PASS)} pass, {verdicts.count(FAIL)} FAIL"
    if verdicts.count(NOT_AVAILABLE):
        text += f"; {verdicts.count(NOT_AVAILABLE)} n/a (the run cannot give the value)"
    return text + "."


def extension_sections(doc: Document, runs: Sequence[RunData], extensions: Sequence[ReportExtension],
                       out_dir: Path, fig_dir: Path, plots: bool, csv_rows: list[list[str]], level: int = 2,
                       campaign_options: Mapping[str, dict] | None = None) -> None:
    """The comparison rows and own figures of each extension that recognises some of ``runs``;
    an extension a campaign file gives options to (``[report.<name>]``) makes its rows with
    ``campaign_rows(runs, options)``."""
    groups = assign(runs, extensions)
    for ext in extensions:
        group = groups.get(ext.name)
        if not group:
            continue
        options = (campaign_options or {}).get(ext.name)
        try:
            if options is not None and hasattr(ext, "campaign_rows"):
                rows = ext.campaign_rows(group, options)
            else:
                rows = ext.rows(group)
        except ValueError as exc:  # an extension found a run unlike its scenario; the message names it
            raise ReportError(f"{ext.name}: {exc}") from exc
        cells = [row_cells(r) for r in rows]
        shown = [list(c) for c in cells]
        for prev, row in zip(cells, shown[1:], strict=False):  # the paper's words once per metric
            if prev[0] == row[0] and prev[5] == row[5]:
                row[5] = ""
        doc.heading(ext.title, level)
        doc.paragraph(verdict_counts(rows))
        doc.table(COLUMNS, shown)
        csv_rows += [[ext.name, *c[:7], _csv_value(r.hil), *c[8:]] for r, c in zip(rows, cells, strict=True)]
        if plots:
            try:
                paths = ext.figures(group, fig_dir)
            except OSError as exc:
                raise ReportError(f"{fig_dir}: the {ext.name} figures cannot be written ({exc})") from exc
            except ValueError as exc:
                raise ReportError(f"{ext.name}: {exc}") from exc
            for p in paths:
                doc.image(p, out_dir)
        print(f"hil report: {ext.name}: {verdict_counts(rows)}", file=sys.stderr)


def campaign_section(doc: Document, camp: cr.Campaign, out_dir: Path, fig_dir: Path, plots: bool,
                     extensions: Sequence[ReportExtension], csv_rows: list[list[str]]) -> None:
    """A campaign's table and figures, and what the extensions make of its case runs."""
    doc.heading(f"Campaign {camp.name}")
    ok = int(camp.completed().sum())
    doc.paragraph(f"`{camp.folder}`: {camp.n_cases} cases, {ok} completed"
                  + (f", {camp.n_cases - ok} not" if ok < camp.n_cases else "") + "; swept: "
                  + (", ".join(f"`{p.removeprefix('set.')}`" for p in camp.swept) or "nothing")
                  + (" (Monte-Carlo: histograms below)" if cr.is_monte_carlo(camp) else "") + ".")
    if camp.common:
        common = ", ".join(f"`{k.removeprefix('set.')}={v}`" for k, v in camp.common.items())
        doc.paragraph(f"Every case sets: {common}.")
    header, rows = cr.table(camp)
    doc.table(header, rows)
    if plots:
        fig_dir.mkdir(parents=True, exist_ok=True)
        for p in cr.campaign_figures(camp, fig_dir):
            doc.image(p, out_dir)
    wanted = []
    for d in camp.run_dirs():
        peek = load_run(d, with_trace=False)
        if any(e.recognises(peek) for e in extensions):
            wanted.append(load_run(d))
    if wanted:
        assign_legends(wanted)
        extension_sections(doc, wanted, extensions, out_dir, fig_dir, plots, csv_rows, level=3,
                           campaign_options=camp.report_options)


def build_report(runs: Sequence[RunData], out_dir: Path, *, campaigns: Sequence[cr.Campaign] = (),
                 plots: bool = True, extensions: Sequence[ReportExtension] | None = None) -> Document:
    """Write report.md, report.html, report.csv, metrics.csv and the PNGs into ``out_dir``."""
    runs = list(runs)
    extensions = list(report_extensions() if extensions is None else extensions)
    check_one_plant(runs)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ReportError(f"{out_dir}: cannot create the report folder ({exc})") from exc
    doc = Document("hil report")
    sources = [f"`{r.run_dir}`" for r in runs] + [f"`{c.folder}` (campaign)" for c in campaigns]
    doc.paragraph("Input: " + ", ".join(sources))
    doc.paragraph("Files next to this page: `report.md` (the same content), `report.csv` (the published-value "
                  "rows), `metrics.csv` (the tracking metrics, full precision) and the PNGs.")
    doc.paragraph(NA_NOTE)
    csv_rows: list[list[str]] = [["scenario", *COLUMNS]]
    metrics_csv: list[list[str]] | None = None
    if runs:
        diffs = assign_legends(runs)
        doc.heading("Runs")
        doc.table(*runs_table(runs, diffs))
        if plots and len(runs) <= MAX_OVERLAY_RUNS:
            doc.heading("Tracked signals: reference (dashed) vs output, error, command")
            for p in signal_figures(runs, out_dir):
                doc.image(p, out_dir)
        elif plots:
            doc.paragraph(f"{len(runs)} runs: too many to overlay (at most {MAX_OVERLAY_RUNS}); no per-signal figures.")
        (head, rows), (step_head, step_rows), metrics_csv = metrics_tables(runs)
        doc.heading("Tracking metrics per run and signal")
        doc.paragraph("e = ref − y in the signal's unit; IAE = ∫|e| dt. Steps are found in the traced reference "
                      "(a change between two holds); settling time: from the step until y stays within 2 % of the "
                      "step size of the new value up to the next step.")
        doc.table(head, rows)
        if step_rows:
            doc.heading("Steps of the reference", 3)
            doc.table(step_head, step_rows)
        if any(e.recognises(r) for r in runs for e in extensions):
            doc.heading("Published results")
            doc.paragraph(LEGEND)
            extension_sections(doc, runs, extensions, out_dir, out_dir, plots, csv_rows, level=3)
    for camp in campaigns:
        sub = out_dir if len(campaigns) == 1 and not runs else out_dir / camp.name
        campaign_section(doc, camp, out_dir, sub, plots, extensions, csv_rows)
    _write(out_dir / "report.md", doc.markdown())
    _write(out_dir / "report.html", doc.html())
    _write_csv(out_dir / "report.csv", csv_rows)
    if metrics_csv is not None:
        _write_csv(out_dir / "metrics.csv", metrics_csv)
    return doc


def _write(path: Path, text: str) -> None:
    try:
        path.write_text(text)
    except OSError as exc:
        raise ReportError(f"{path}: cannot write ({exc})") from exc


def _write_csv(path: Path, rows: list[list[str]]) -> None:
    try:
        with path.open("w", newline="") as f:
            csv.writer(f).writerows(rows)
    except OSError as exc:
        raise ReportError(f"{path}: cannot write ({exc})") from exc


def default_out_dir(base: Path = Path("reports")) -> Path:
    """A new ``reports/<date>-<time>[-n]/`` folder name (not created)."""
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    out, n = base / stamp, 2
    while out.exists():
        out, n = base / f"{stamp}-{n}", n + 1
    return out


def check_out_dir(out: Path, folders: Sequence[Path]) -> None:
    """``ReportError`` when ``out`` is a run folder or inside one: a report never writes there."""
    resolved = out.resolve()
    for d in folders:
        if resolved == d.resolve() or d.resolve() in resolved.parents:
            raise ReportError(f"--out {out} is inside the run folder {d}: hil report never writes into a run "
                              "folder; give another --out")


def report_command(paths: Sequence[str], out_dir: str | None) -> int:
    """Entry point of ``hil report``: 0 on success, 2 (``ReportError``) when an input cannot be
    read or the report cannot be written; the message names the file."""
    runs, campaigns = [], []
    for p in map(Path, paths):
        if cr.is_campaign(p):
            campaigns.append(cr.load_campaign(p))
        else:
            runs.append(load_run(p))
    out = Path(out_dir) if out_dir else default_out_dir()
    check_out_dir(out, [r.run_dir for r in runs] + [d for c in campaigns for d in c.run_dirs()])
    doc = build_report(runs, out, campaigns=campaigns)
    print(doc.markdown())
    print(f"\nwrote {out / 'report.html'}, {out / 'report.md'}, report.csv and {len(doc.images())} PNGs",
          file=sys.stderr)
    return 0
