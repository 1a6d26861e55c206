"""The comparison report: leaderboard, crop-shift table and figures, in Markdown and HTML.

The leaderboard ranks adapters by their mean AUC-PR over the ranked protocol's pairs on the full
images. An adapter is ranked only if its results for every crop shift of the viewpoint test are
present; otherwise it is listed as unranked with the missing views named.
"""

from __future__ import annotations

import html
from fractions import Fraction
import json
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

from placebench.atomic import atomic_path, write_json, write_text  # noqa: E402
from placebench.benchmark import Benchmark  # noqa: E402
from placebench.registry import output_name  # noqa: E402
from placebench.views import CROP_SHIFTS, CROP_VIEWS, FULL, OFFSET40  # noqa: E402

MAIN_METRICS = ("auc_pr", "recall_at_100_precision", "f1_max", "recall_at_1", "match_accuracy")
METRIC_LABELS = {
    "auc_pr": "AUC-PR",
    "recall_at_100_precision": "R@100%P",
    "f1_max": "F1max",
    "recall_at_1": "R@1",
    "match_accuracy": "match accuracy",
    "extended_precision": "EP",
}


@dataclass
class Section:
    heading: str
    text: str = ""
    table: pd.DataFrame | None = None
    figure: str | None = None
    caption: str = ""
    notes: list[str] = field(default_factory=list)


def _adapter_summary(rows: pd.DataFrame) -> dict:
    """One adapter's label, main metrics on the full images and recall@1 per crop shift, means over pairs."""
    full = rows[rows["view"] == FULL]
    summary = {"label": full["label"].iloc[0]}
    summary.update({METRIC_LABELS[m]: full[m].mean() for m in MAIN_METRICS})
    for shift, view_name in zip(CROP_SHIFTS, CROP_VIEWS):
        summary[f"R@1 crop s{shift}"] = rows[rows["view"] == view_name]["recall_at_1"].mean()
    return summary


def leaderboard(metrics: pd.DataFrame, *, protocol: str, adapters: list[str]) -> tuple[pd.DataFrame, dict[str, list[str]]]:
    """Ranked table of adapters and the unranked ones with the views they lack.

    Parameters
    ----------
    metrics : one row per (protocol, pair, adapter, view) with the metric columns.
    protocol : the protocol whose pairs rank the adapters.
    adapters : the adapters expected.
    """
    rows = metrics[metrics["protocol"] == protocol]
    pairs = sorted(rows["pair"].unique())
    ranked, unranked = [], {}
    for adapter in adapters:
        mine = rows[rows["adapter"] == adapter]
        missing = [
            f"{pair}:{view}"
            for pair in pairs
            for view in (FULL, *CROP_VIEWS)
            if mine[(mine["pair"] == pair) & (mine["view"] == view)].empty
        ]
        if missing:
            unranked[adapter] = missing
            continue
        ranked.append({"adapter": adapter, **_adapter_summary(mine)})
    table = pd.DataFrame(ranked)
    if not table.empty:
        table = table.sort_values(["AUC-PR", "adapter"], ascending=[False, True], kind="stable").reset_index(drop=True)
        table.insert(0, "rank", range(1, len(table) + 1))
    return table, unranked


def crop_shift_table(metrics: pd.DataFrame, *, protocol: str, metric: str = "recall_at_1") -> pd.DataFrame:
    """Mean ``metric`` over the protocol's pairs: one row per adapter, one column per view."""
    rows = metrics[metrics["protocol"] == protocol]
    table = rows.pivot_table(index="label", columns="view", values=metric, aggfunc="mean")
    order = [v for v in (FULL, *CROP_VIEWS) if v in table.columns]
    return table[order].reset_index().rename(columns={"label": "adapter"})


def alternate_split_table(metrics: pd.DataFrame, *, protocol: str) -> pd.DataFrame:
    """Percentage of correct matches per offset (rows adapters, columns offsets), full images."""
    rows = metrics[(metrics["protocol"] == protocol) & (metrics["view"] == FULL)].copy()
    rows["offset"] = rows["pair"].str.extract(r"-o(\d+of\d+)$")[0].str.replace("of", "/")
    rows["correct %"] = 100 * rows["recall_at_1"]
    table = rows.pivot_table(index="label", columns="offset", values="correct %", aggfunc="mean")
    table = table[sorted(table.columns, key=Fraction)]
    return table.reset_index().rename(columns={"label": "adapter"})


def experiment_table(metrics: pd.DataFrame, *, protocol: str, adapters: list[str]) -> pd.DataFrame:
    """Main metrics (full images) and recall@1 per crop shift, mean over the protocol's pairs, in ``adapters`` order."""
    rows = metrics[metrics["protocol"] == protocol]
    entries = []
    for adapter in adapters:
        mine = rows[rows["adapter"] == adapter]
        if mine[mine["view"] == FULL].empty:
            continue
        summary = _adapter_summary(mine)
        entries.append({"adapter": summary.pop("label"), **summary})
    return pd.DataFrame(entries)


def lowry_andreasson_table(metrics: pd.DataFrame, *, protocol: str) -> pd.DataFrame:
    """Percentage of queries whose top-1 match lies within 2 positions of a true match, crops offset by 40%."""
    rows = metrics[(metrics["protocol"] == protocol) & (metrics["view"] == OFFSET40)].copy()
    rows["correct %"] = 100 * rows["top1_within_2"]
    table = rows.pivot_table(index="label", columns="pair", values="correct %", aggfunc="mean")
    return table.reset_index().rename(columns={"label": "adapter"})


def _pr_figure(curves: pd.DataFrame, *, protocol: str, path: Path, title: str,
               adapters: list[str] | None = None) -> None:
    rows = curves[(curves["protocol"] == protocol) & (curves["view"] == FULL)]
    if adapters is not None:
        rows = rows[rows["adapter"].isin(adapters)]
    pairs = sorted(rows["pair"].unique())
    cols = min(3, len(pairs))
    nrows = -(-len(pairs) // cols)
    fig, axes = plt.subplots(nrows, cols, figsize=(4.2 * cols, 3.6 * nrows), squeeze=False)
    for ax, pair in zip(axes.ravel(), pairs):
        for label, group in rows[rows["pair"] == pair].groupby("label", sort=True):
            ax.plot(group["recall"], group["precision"], label=label, drawstyle="steps-post")
        ax.set(title=f"{pair.replace('-', ' → ')}", xlabel="recall", ylabel="precision", xlim=(0, 1), ylim=(0, 1.02))
        ax.grid(alpha=0.3)
    for ax in axes.ravel()[len(pairs):]:
        ax.axis("off")
    axes.ravel()[0].legend(fontsize=7, loc="lower left")
    fig.suptitle(title)
    fig.tight_layout()
    _save(fig, path)


def _crop_figure(table: pd.DataFrame, *, path: Path, title: str) -> None:
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    shift_columns = [c for c in table.columns if c.startswith("crop48-s")]
    shifts = [int(c.removeprefix("crop48-s")) for c in shift_columns]
    for _, row in table.iterrows():
        ax.plot(shifts, [row[c] for c in shift_columns], marker="o", label=row["adapter"])
    ax.set(xlabel="query crop shift (pixels, 48x32 crops)", ylabel="recall@1", ylim=(0, 1.02), title=title)
    ax.set_xticks(list(CROP_SHIFTS))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    _save(fig, path)


def _save(fig, path: Path) -> None:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, metadata={"Software": None})
    plt.close(fig)


def _markdown(title: str, sections: list[Section]) -> str:
    lines = [f"# {title}", ""]
    for section in sections:
        lines += [f"## {section.heading}", ""]
        if section.text:
            lines += [section.text, ""]
        if section.table is not None:
            lines += [section.table.to_markdown(index=False, floatfmt=".3f"), ""]
        if section.figure:
            lines += [f"![{section.caption}]({section.figure})", "", f"*{section.caption}*", ""]
        lines += [f"- {note}" for note in section.notes] + ([""] if section.notes else [])
    return "\n".join(lines)


def _html(title: str, sections: list[Section]) -> str:
    parts = [
        "<!DOCTYPE html>",
        f"<html><head><meta charset='utf-8'><title>{html.escape(title)}</title>",
        "<style>body{font-family:sans-serif;max-width:70em;margin:auto;padding:1em}"
        "table{border-collapse:collapse}td,th{border:1px solid #bbb;padding:2px 6px;text-align:right}"
        "pre{background:#f4f4f4;padding:1em;overflow:auto}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
    ]
    for section in sections:
        parts.append(f"<h2>{html.escape(section.heading)}</h2>")
        if section.text:
            parts += [f"<p>{html.escape(p)}</p>" for p in section.text.split("\n\n")]
        if section.table is not None:
            parts.append(section.table.to_html(index=False, float_format="{:.3f}".format, border=0))
        if section.figure:
            parts.append(
                f"<figure><img src='{html.escape(section.figure)}' alt='{html.escape(section.caption)}'>"
                f"<figcaption>{html.escape(section.caption)}</figcaption></figure>"
            )
        if section.notes:
            parts.append("<ul>" + "".join(f"<li>{html.escape(n)}</li>" for n in section.notes) + "</ul>")
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


def _describe_ground_truth(bench: Benchmark) -> str:
    spec = bench.ground_truth
    if spec["kind"] == "position":
        return (f"a database frame is a true match of a query frame when their GPS positions (interpolated to the "
                f"frame times, never across gaps longer than {spec['max_gap_s']:g} s) lie within "
                f"{spec['radius_m']:g} m")
    if spec["kind"] == "pairs":
        return f"the true pairs listed in {spec['file']} (converted from format {spec.get('format', 'csv')})"
    return f"same frame index within ±{spec['tolerance_frames']} frames (frame-synchronised recordings)"


def _protocol_text(bench: Benchmark, protocol: str) -> str:
    spec = bench.protocols[protocol]
    if spec["kind"] == "season_pairs":
        pairs = ", ".join(f"{db} (database) → {q} (query)" for db, q in bench.season_pairs(protocol))
        return f"Season pairs: {pairs}. Ground truth: {_describe_ground_truth(bench)}."
    return (f"Alternate-frame split of the {spec['traversal']} traversal at {spec['fps']:g} fps: database = frames at "
            f"k·step, query = frames at k·step + offset, step = {spec['step_s']:g} s, offsets as fractions of the "
            f"step; a match is correct when it is the same k (±{spec.get('tolerance_frames', 0)}).")


def _loop_section(bench: Benchmark, loops: pd.DataFrame) -> Section:
    exclusion = bench.loop_closure["exclusion_frames"]
    has_truth = "auc_pr" in loops.columns
    text = ("A sequence is one traversal, or traversals driven one after the other (a+b: the route revisited in "
            f"another condition). Each frame proposes the most similar earlier frame as a loop closure, ignoring the "
            f"last {exclusion} frames; sweeping a threshold on the distance gives precision and recall. ")
    text += (f"A proposal is correct when the two frames show the same place: {_describe_ground_truth(bench)}."
             if has_truth else "This benchmark has no place ground truth, so only the self-similarity matrices are shown.")
    columns = [c for c in ("sequence", "label", "n_frames", "frames_with_revisit", "auc_pr",
                           "recall_at_100_precision", "f1_max") if c in loops.columns]
    section = Section("Loop closure", text, table=loops[columns].rename(columns={"label": "adapter", **METRIC_LABELS}))
    section.notes = [f"self-similarity matrix: loops/{row.sequence}-{row.adapter}.png" for row in loops.itertuples()]
    first = loops.iloc[-1]
    section.figure = f"loops/{first['sequence']}-{first['adapter']}.png"
    section.caption = (f"Self-similarity matrix of the sequence {first['sequence']} with {first['label']} "
                       "(distance between every pair of frames; an off-diagonal valley is a revisit).")
    return section


def render_report(bench: Benchmark, metrics: pd.DataFrame, curves: pd.DataFrame, *, provenance: dict,
                  out_dir: str | Path, loops: pd.DataFrame | None = None,
                  extra_sections: list[Section] | None = None) -> None:
    """Write ``report.md``, ``report.html``, the tables (CSV and Parquet) and figures into ``out_dir``."""
    from placebench.pipeline import write_table

    out_dir = Path(out_dir)
    protocol = bench.ranked_protocol()
    labels = dict(zip(metrics["adapter"], metrics["label"]))
    board, unranked = leaderboard(metrics, protocol=protocol, adapters=list(bench.adapter_outputs))
    crops = crop_shift_table(metrics, protocol=protocol)
    views_note = ("Viewpoint test: both sides cropped to 48x32 (database columns 8..55, 0-based), the query's crop "
                  "shifted right by 0, 1, 2, 4 and 6 pixels.")
    sections = [
        Section("About this benchmark", f"{bench.description.strip()}\n\nDataset: {bench.dataset}. "
                f"Frames: {bench.frames['width']}x{bench.frames['height']} grey at {bench.frames['fps']:g} fps. "
                f"Ground truth: {_describe_ground_truth(bench)}. {views_note}"),
        Section(
            "Leaderboard",
            f"Protocol {protocol!r} ({_protocol_text(bench, protocol)}) Metrics are means over the pairs, on the full "
            "images; adapters are ranked by AUC-PR (step integration of the precision-recall curve swept over each "
            "adapter's score). R@1 crop sS is recall@1 in the viewpoint test with shift S. An adapter without every "
            "crop result is not ranked.",
            table=board,
        ),
    ]
    if unranked:
        sections.append(Section("Not ranked", "These adapters lack viewpoint-test results and are not ranked.",
                                notes=[f"{a}: missing {', '.join(v)}" for a, v in sorted(unranked.items())]))
    _crop_figure(crops, path=out_dir / "crop_shift.png", title=f"{bench.name}: viewpoint test ({protocol})")
    sections.append(Section("Viewpoint test", f"Recall@1 per view, mean over the pairs of {protocol!r}. {views_note}",
                            table=crops, figure="crop_shift.png",
                            caption=f"Recall@1 against the query crop shift, {bench.title}, protocol {protocol}."))
    _pr_figure(curves, protocol=protocol, path=out_dir / "pr.png", title=f"{bench.name}: precision-recall ({protocol})")
    sections.append(Section("Precision-recall", "", figure="pr.png",
                            caption=f"Precision against recall on the full images for every pair of {protocol!r}, "
                                    f"{bench.title}; one curve per adapter."))
    for name, spec in bench.experiments.items():
        adapters = [output_name(a) for a in spec["adapters"]]
        figure = f"experiment-{name}.png"
        _pr_figure(curves, protocol=protocol, path=out_dir / figure, adapters=adapters,
                   title=f"{bench.name}: {spec['title']}")
        sections.append(Section(
            f"Experiment: {spec['title']}",
            f"{spec.get('description', '').strip()} Protocol {protocol!r}, means over its pairs; "
            f"R@1 crop sS is recall@1 in the viewpoint test with shift S.",
            table=experiment_table(metrics, protocol=protocol, adapters=adapters),
            figure=figure,
            caption=f"Precision against recall on the full images, {spec['title'].lower()}, {bench.title}.",
        ))
    sections.append(Section(
        "Lowry and Andreasson protocol",
        "For each query the top-1 database image is correct when it lies within D = 2 positions of a true match; "
        "database and query crops are offset from one another by 40% of the image width (the offset40 view). "
        f"Percentage of queries with a true match that are correct, per pair of {protocol!r}.",
        table=lowry_andreasson_table(metrics, protocol=protocol),
    ))
    for name, spec in bench.protocols.items():
        if spec["kind"] == "alternate_split":
            table = alternate_split_table(metrics, protocol=name)
            sections.append(Section(f"Protocol {name}: percentage correct per offset",
                                    _protocol_text(bench, name), table=table))
            write_table(table, out_dir / f"{name}.parquet")
        else:
            rows = metrics[(metrics["protocol"] == name) & (metrics["view"] == FULL)]
            table = rows[["pair", "label", *MAIN_METRICS, "extended_precision"]].rename(
                columns={"label": "adapter", **METRIC_LABELS})
            sections.append(Section(f"Protocol {name}: every pair", _protocol_text(bench, name), table=table))
    if loops is not None and not loops.empty:
        sections.append(_loop_section(bench, loops))
    sections.extend(extra_sections or [])
    sections.append(Section(
        "Provenance",
        f"git commit {provenance['git_commit']}; benchmark definition {bench.source}.",
        notes=[f"adapter {labels.get(a, a)}: {json.dumps(p, sort_keys=True)}" for a, p in
               sorted(provenance["adapters"].items())]
        + [f"input {name}: sha256 {digest}" for name, digest in sorted(provenance["inputs"].items())]
        + [f"{pkg} {version}" for pkg, version in sorted(provenance["packages"].items())],
    ))
    write_table(board, out_dir / "leaderboard.parquet")
    write_table(crops, out_dir / "crop_shift.parquet")
    for stem, table in (("leaderboard", board), ("crop_shift", crops)):
        with atomic_path(out_dir / f"{stem}.csv") as tmp:
            table.to_csv(tmp, index=False, float_format="%.6g")
    write_json(provenance, out_dir / "provenance.json")
    title = f"placebench report: {bench.title}"
    write_text(_markdown(title, sections), out_dir / "report.md")
    write_text(_html(title, sections), out_dir / "report.html")
