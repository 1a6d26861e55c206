"""The comparison report: leaderboard, crop-shift table and figures, in Markdown and HTML.

The leaderboard ranks adapters by their mean AUC-PR over the ranked protocol's pairs on the full
images. An adapter is ranked only if its results for every crop shift of the viewpoint test are
present; otherwise it is listed as unranked with the missing views named. Where the per-query
outcomes are given, every R@1, R@N, AUC-PR and within-D figure gets a bootstrap interval and
neighbouring ranks a paired test (:mod:`placebench.evaluation.stats`).
"""

from __future__ import annotations

import html
import re
from collections.abc import Sequence
import json
from dataclasses import dataclass, field
from pathlib import Path

from placebench.reporting.figures import plt
import pandas as pd  # noqa: E402

from placebench.adapters.registry import output_name  # noqa: E402
from placebench.atomic import atomic_path, write_json, write_text  # noqa: E402
from placebench.evaluation import metrics  # noqa: E402
from placebench.evaluation.stats import BootstrapSettings, format_interval, holm, interval, paired_p_value, resampled  # noqa: E402
from placebench.pipeline import outcomes_of_frame  # noqa: E402
from placebench.protocols.benchmark import Benchmark  # noqa: E402
from placebench.protocols.views import DEFAULT_VIEW_SETS, FULL, OFFSET40, VIEWPOINT, View, view  # noqa: E402

MAIN_METRICS = ("auc_pr", "recall_at_100_precision", "f1_max", "recall_at_1", "recall_at_5", "recall_at_10",
                "recall_at_20", "match_accuracy")
METRIC_LABELS = {
    "auc_pr": "AUC-PR",
    "recall_at_100_precision": "R@100%P",
    "f1_max": "F1max",
    "recall_at_1": "R@1",
    "recall_at_5": "R@5",
    "recall_at_10": "R@10",
    "recall_at_20": "R@20",
    "match_accuracy": "match accuracy",
    "extended_precision": "EP",
    "top1_within_2": "top-1 within 2",
}
#: The metrics that get a bootstrap interval, each a function of per-query outcomes.
INTERVAL_METRICS = {
    "auc_pr": metrics.AucPr(),
    **{f"recall_at_{n}": metrics.RecallAtN(n) for n in metrics.RECALL_NS},
    "top1_within_2": metrics.WithinD(),
}
#: Columns of the leaderboard whose figure is shown with its interval.
LEADERBOARD_INTERVALS = ("auc_pr", "recall_at_1", "recall_at_5", "recall_at_10", "recall_at_20")
#: The crop-shift series of a definition that declares no views (crop48-s0 .. s6).
DEFAULT_CROPS = tuple(v for v in map(view, DEFAULT_VIEW_SETS[VIEWPOINT]) if v.is_crop_shift)
SEQUENCE_NOTE = ("R@5, R@10 and R@20 are n/a for sequence methods (SeqSLAM, seq(...)): the sequence search "
                 "returns one best-scoring trajectory per query, and a runner-up start is not a ranked "
                 "alternative (it is taken outside a window around the best only to score the best's "
                 "uniqueness), so they have no ranking to count in; their R@1 is their match.")


@dataclass
class Section:
    heading: str
    text: str = ""
    table: pd.DataFrame | None = None
    figure: str | None = None
    caption: str = ""
    notes: list[str] = field(default_factory=list)


class Intervals:
    """Bootstrap intervals and resampled values of the metrics of one benchmark's per-query outcomes.

    ``queries`` has one row per (protocol, pair, adapter, view, query) with the outcome columns
    (:func:`placebench.pipeline.outcomes_frame`). Results are computed on first use and kept.
    """

    def __init__(self, queries: pd.DataFrame, *, settings: BootstrapSettings):
        self.settings = settings
        self._groups = {key: frame for key, frame in queries.groupby(["protocol", "pair", "adapter", "view"], sort=True)}
        self._cache: dict = {}

    def has(self, protocol: str, pairs: list[str], adapter: str, view: str) -> bool:
        return all((protocol, pair, adapter, view) in self._groups for pair in pairs)

    def resampled(self, protocol: str, pairs: list[str], adapter: str, view: str):
        """(estimate by metric, resampled values by metric): means over ``pairs``."""
        key = (protocol, tuple(pairs), adapter, view)
        if key not in self._cache:
            runs = {f"{protocol}/{pair}": outcomes_of_frame(self._groups[(protocol, pair, adapter, view)])
                    for pair in pairs}
            self._cache[key] = resampled(runs, INTERVAL_METRICS, settings=self.settings)
        return self._cache[key]

    def interval(self, protocol: str, pairs: list[str], adapter: str, view: str, metric: str) -> tuple[float, float]:
        if not self.has(protocol, pairs, adapter, view):
            return float("nan"), float("nan")
        return interval(self.resampled(protocol, pairs, adapter, view)[1][metric], level=self.settings.level)


def _adapter_summary(rows: pd.DataFrame, *, intervals: Intervals | None = None, protocol: str = "",
                     adapter: str = "", crops: Sequence[View] = DEFAULT_CROPS) -> dict:
    """One adapter's label, main metrics on the full images and recall@1 per crop shift, means over
    pairs; with ``intervals``, ``<label> lo`` and ``<label> hi`` for the figures that have one."""
    full = rows[rows["view"] == FULL]
    pairs = sorted(full["pair"].unique())
    summary = {"label": full["label"].iloc[0]}
    for m in MAIN_METRICS:
        if m in full.columns:
            summary[METRIC_LABELS[m]] = full[m].mean()
            if intervals is not None and m in LEADERBOARD_INTERVALS:
                low, high = intervals.interval(protocol, pairs, adapter, FULL, m)
                summary[f"{METRIC_LABELS[m]} lo"], summary[f"{METRIC_LABELS[m]} hi"] = low, high
    for crop in crops:
        summary[f"R@1 crop s{crop.shift}"] = rows[rows["view"] == crop.name]["recall_at_1"].mean()
    return summary


def leaderboard(metrics: pd.DataFrame, *, protocol: str, adapters: list[str], intervals: Intervals | None = None,
                crops: Sequence[View] = DEFAULT_CROPS) -> tuple[pd.DataFrame, dict[str, list[str]]]:
    """Ranked table of adapters and the unranked ones with the views they lack.

    Parameters
    ----------
    metrics : one row per (protocol, pair, adapter, view) with the metric columns.
    protocol : the protocol whose pairs rank the adapters.
    adapters : the adapters expected.
    intervals : where given, the interval bounds of the AUC-PR and recall@N columns.
    crops : the viewpoint test's crop-shift series (:meth:`placebench.protocols.benchmark.Benchmark.crop_series`).
    """
    rows = metrics[metrics["protocol"] == protocol]
    pairs = sorted(rows["pair"].unique())
    ranked, unranked = [], {}
    for adapter in adapters:
        mine = rows[rows["adapter"] == adapter]
        missing = [
            f"{pair}:{view}"
            for pair in pairs
            for view in (FULL, *(crop.name for crop in crops))
            if mine[(mine["pair"] == pair) & (mine["view"] == view)].empty
        ]
        if missing:
            unranked[adapter] = missing
            continue
        ranked.append({"adapter": adapter, **_adapter_summary(mine, intervals=intervals, protocol=protocol,
                                                             adapter=adapter, crops=crops)})
    table = pd.DataFrame(ranked)
    if not table.empty:
        table = table.sort_values(["AUC-PR", "adapter"], ascending=[False, True], kind="stable").reset_index(drop=True)
        table.insert(0, "rank", range(1, len(table) + 1))
    return table, unranked


def paired_comparisons(board: pd.DataFrame, intervals: Intervals, *, protocol: str, pairs: list[str],
                       metric: str = "auc_pr") -> pd.DataFrame:
    """A paired bootstrap test of ``metric`` (full images, mean over ``pairs``) for every two ranked
    adapters, with Holm's correction over all of them.

    Returns
    -------
    One row per pair of adapters, higher-ranked first: ``adapter``, ``other``, ``difference``,
    ``p``, ``p (Holm)``, ``significant`` (adjusted p below the settings' alpha).
    """
    names = list(board["adapter"]) if not board.empty else []
    rows = []
    for i, first in enumerate(names):
        for second in names[i + 1:]:
            estimate_a, values_a = intervals.resampled(protocol, pairs, first, FULL)
            estimate_b, values_b = intervals.resampled(protocol, pairs, second, FULL)
            delta = estimate_a[metric] - estimate_b[metric]
            rows.append({"adapter": first, "other": second, "difference": delta,
                         "p": paired_p_value(delta, values_a[metric] - values_b[metric])})
    table = pd.DataFrame(rows, columns=["adapter", "other", "difference", "p"])
    table["p (Holm)"] = holm(table["p"].to_numpy()) if len(table) else []
    table["significant"] = table["p (Holm)"] < intervals.settings.alpha
    return table


def _with_next_rank(board: pd.DataFrame, comparisons: pd.DataFrame) -> pd.DataFrame:
    """The leaderboard with a column saying whether each adapter differs significantly from the next."""
    board = board.copy()
    marks = []
    for i, adapter in enumerate(board["adapter"]):
        if i + 1 == len(board):
            marks.append("")
            continue
        row = comparisons[(comparisons["adapter"] == adapter) & (comparisons["other"] == board["adapter"].iloc[i + 1])]
        p = float(row["p (Holm)"].iloc[0])
        marks.append(f"{'yes' if bool(row['significant'].iloc[0]) else 'no'} (p = {p:.3g})")
    board["differs from next"] = marks
    return board


def _side(text: str) -> tuple[str, str]:
    """``seqslam`` -> (seqslam, full); ``seqslam@crop48-s6`` -> (seqslam, crop48-s6)."""
    adapter, _, view = text.partition("@")
    return output_name(adapter), view or FULL


def check_claim(claim: dict, metrics: pd.DataFrame, *, protocol: str, pairs: list[str],
                intervals: Intervals | None, labels: dict[str, str]) -> str:
    """One line saying whether this run supports, contradicts or cannot tell a paper's claim.

    ``claim`` holds ``text`` and ``source`` (quoted as they are), ``metric`` (a metric with an
    interval) and ``expect``: comparisons ``"A > B"``, each side an adapter or ``adapter@view``.
    Each comparison is a paired bootstrap test of the metric (mean over ``pairs``), Holm-corrected
    over the claim's comparisons: the run *supports* the claim when every comparison is significant
    in the expected direction, *contradicts* it when any is significant in the opposite direction,
    and otherwise *cannot tell*.
    """
    metric = claim["metric"]
    head = f"Claim ({claim['source']}): \u201c{claim['text']}\u201d"
    if intervals is None:
        return f"{head} This run CANNOT TELL: the report has no per-query outcomes to test it with."
    tests = []
    for expectation in claim["expect"]:
        left, right = (_side(part.strip()) for part in expectation.split(">"))
        if not (intervals.has(protocol, pairs, *left) and intervals.has(protocol, pairs, *right)):
            return f"{head} This run CANNOT TELL: {expectation} has no results in it."
        estimate_a, values_a = intervals.resampled(protocol, pairs, *left)
        estimate_b, values_b = intervals.resampled(protocol, pairs, *right)
        delta = estimate_a[metric] - estimate_b[metric]
        tests.append((left, right, estimate_a[metric], estimate_b[metric], delta,
                      paired_p_value(delta, values_a[metric] - values_b[metric])))
    adjusted = holm([t[5] for t in tests])
    alpha = intervals.settings.alpha
    agrees = [delta > 0 and p < alpha for (*_, delta, _), p in zip(tests, adjusted)]
    opposes = [delta < 0 and p < alpha for (*_, delta, _), p in zip(tests, adjusted)]
    verdict = "supports" if all(agrees) else "contradicts" if any(opposes) else "cannot tell"

    def name(side):
        adapter, view = side
        return labels.get(adapter, adapter) + ("" if view == FULL else f" ({view})")

    details = "; ".join(
        f"{name(left)} {a:.3f} vs {name(right)} {b:.3f}: expected higher, "
        f"{'higher' if delta > 0 else 'lower' if delta < 0 else 'equal'} by {abs(delta):.3f}, p = {p:.3g} (Holm)"
        for (left, right, a, b, delta, _), p in zip(tests, adjusted))
    label = METRIC_LABELS.get(metric, metric)
    against = [f"{name(left)} is not above {name(right)} but below it by {abs(delta):.3f} (p = {p:.3g})"
               for (left, right, _, _, delta, _), p, no in zip(tests, adjusted, opposes) if no]
    if verdict == "supports":
        sentence = f"This run SUPPORTS the claim: every comparison of {label} goes the claimed way at {alpha:g}."
    elif verdict == "contradicts":
        sentence = (f"This run CONTRADICTS the claim: at least one comparison of {label} goes significantly the "
                    f"other way at {alpha:g}: {'; '.join(against)}.")
    else:
        sentence = (f"This run CANNOT TELL: no comparison of {label} goes significantly against the claim, but "
                    f"not every one goes significantly its way at {alpha:g}.")
    return f"{head} {sentence} Protocol {protocol!r}, mean over its pairs: {details}."


def condition_tables(queries: pd.DataFrame, *, protocol: str, adapters: list[str],
                     labels: dict[str, str]) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Recall@1 on the full images by query condition and by segment of the route, queries of the
    protocol's pairs pooled (known positive queries only).

    Returns
    -------
    (one row per adapter: R@1 over all, near-black, stationary and the other queries, with their
    counts in the column names; one row per adapter, one column per segment)
    """
    from placebench.evaluation.conditions import SEGMENTS

    rows = queries[(queries["protocol"] == protocol) & (queries["view"] == FULL)
                   & queries["known"].astype(bool) & queries["positive"].astype(bool)]
    first = rows[rows["adapter"] == adapters[0]] if adapters else rows.iloc[:0]
    subsets = {"all": lambda r: r["correct"] == r["correct"],
               "near-black": lambda r: r["near_black"].astype(bool),
               "stationary": lambda r: r["stationary"].astype(bool),
               "other": lambda r: ~(r["near_black"].astype(bool) | r["stationary"].astype(bool))}
    names = {key: f"R@1 {key} (n = {int(pick(first).sum())})" for key, pick in subsets.items()}
    by_condition, by_segment = [], []
    for adapter in adapters:
        mine = rows[rows["adapter"] == adapter]
        if mine.empty:
            continue
        entry = {"adapter": labels.get(adapter, adapter)}
        for key, pick in subsets.items():
            chosen = mine[pick(mine)]
            entry[names[key]] = chosen["correct"].mean() if len(chosen) else float("nan")
        by_condition.append(entry)
        segment = {"adapter": labels.get(adapter, adapter)}
        for k in range(SEGMENTS):
            chosen = mine[mine["segment"] == k]
            segment[f"{k + 1}"] = chosen["correct"].mean() if len(chosen) else float("nan")
        by_segment.append(segment)
    return pd.DataFrame(by_condition), pd.DataFrame(by_segment)


def _display(table: pd.DataFrame, *, percent: bool = False) -> pd.DataFrame:
    """A table for the report: each figure with ``<label> lo``/``<label> hi`` columns shown as
    ``0.836 [0.81, 0.86]`` (percentages: ``83.6 [81.2, 86.0]``), p-values to three significant
    digits, other numbers to three decimals, NaN as n/a."""
    shown = pd.DataFrame(index=table.index)
    digits = (1, 1) if percent else (3, 2)
    for column in table.columns:
        if column.endswith(" lo") or column.endswith(" hi"):
            continue
        values = table[column]
        if f"{column} lo" in table.columns:
            shown[column] = [format_interval(v, lo, hi, digits=digits[0], interval_digits=digits[1]) for v, lo, hi in
                             zip(values, table[f"{column} lo"], table[f"{column} hi"])]
        elif pd.api.types.is_float_dtype(values):
            form = "{:.3g}" if column.startswith("p") else f"{{:.{digits[0]}f}}"
            shown[column] = ["n/a" if pd.isna(v) else form.format(v) for v in values]
        else:
            shown[column] = values
    return shown


def _per_view_table(metrics: pd.DataFrame, *, protocol: str, pairs: list[str], intervals: Intervals,
                    crops: Sequence[View] = DEFAULT_CROPS) -> pd.DataFrame:
    """Recall@1 per adapter and view of the viewpoint test, with interval columns."""
    table = crop_shift_table(metrics, protocol=protocol, crops=crops)
    by_label = {label: adapter for adapter, label in
                metrics[metrics["protocol"] == protocol][["adapter", "label"]].drop_duplicates().itertuples(index=False)}
    out = {"adapter": table["adapter"]}
    for view_name in [c for c in table.columns if c != "adapter"]:
        out[view_name] = table[view_name]
        bounds = [intervals.interval(protocol, pairs, by_label[label], view_name, "recall_at_1")
                  for label in table["adapter"]]
        out[f"{view_name} lo"] = [b[0] for b in bounds]
        out[f"{view_name} hi"] = [b[1] for b in bounds]
    return pd.DataFrame(out)


def crop_shift_table(metrics: pd.DataFrame, *, protocol: str, metric: str = "recall_at_1",
                     crops: Sequence[View] = DEFAULT_CROPS) -> pd.DataFrame:
    """Mean ``metric`` over the protocol's pairs: one row per adapter, one column per view (the full
    images and the crop-shift series ``crops``)."""
    rows = metrics[metrics["protocol"] == protocol]
    table = rows.pivot_table(index="label", columns="view", values=metric, aggfunc="mean")
    order = [v for v in (FULL, *(crop.name for crop in crops)) if v in table.columns]
    return table[order].reset_index().rename(columns={"label": "adapter"})


def per_pair_table(metrics: pd.DataFrame, *, protocol: str, view: str, metric: str, column_of=str,
                   sort_key=str, intervals: Intervals | None, percent: bool = True) -> pd.DataFrame:
    """``metric`` (as a percentage) per adapter (rows) and pair (columns named ``column_of(pair)``,
    in ``sort_key`` order), with ``lo``/``hi`` columns from ``intervals``."""
    rows = metrics[(metrics["protocol"] == protocol) & (metrics["view"] == view)]
    scale = 100 if percent else 1
    entries = []
    for adapter in dict.fromkeys(rows["adapter"]):
        mine = rows[rows["adapter"] == adapter]
        entry = {"adapter": mine["label"].iloc[0]}
        for pair in sorted(mine["pair"], key=sort_key):
            column = column_of(pair)
            entry[column] = scale * mine[mine["pair"] == pair][metric].mean()
            if intervals is not None:
                low, high = intervals.interval(protocol, [pair], adapter, view, metric)
                entry[f"{column} lo"], entry[f"{column} hi"] = scale * low, scale * high
        entries.append(entry)
    return pd.DataFrame(entries)


def experiment_table(metrics: pd.DataFrame, *, protocol: str, adapters: list[str],
                     intervals: Intervals | None = None, crops: Sequence[View] = DEFAULT_CROPS) -> pd.DataFrame:
    """Main metrics (full images) and recall@1 per crop shift, mean over the protocol's pairs, in ``adapters`` order."""
    rows = metrics[metrics["protocol"] == protocol]
    entries = []
    for adapter in adapters:
        mine = rows[rows["adapter"] == adapter]
        if mine[mine["view"] == FULL].empty:
            continue
        summary = _adapter_summary(mine, intervals=intervals, protocol=protocol, adapter=adapter, crops=crops)
        entries.append({"adapter": summary.pop("label"), **summary})
    return pd.DataFrame(entries)


def lowry_andreasson_table(metrics: pd.DataFrame, *, protocol: str, intervals: Intervals | None = None,
                           offset_view: str = OFFSET40) -> pd.DataFrame:
    """Percentage of queries whose top-1 match lies within 2 positions of *the* correct match, crops
    offset from one another (``offset_view``, by default by 40%)."""
    return per_pair_table(metrics, protocol=protocol, view=offset_view, metric="top1_within_2",
                          intervals=intervals)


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


def _crop_figure(table: pd.DataFrame, *, path: Path, title: str, crops: Sequence[View] = DEFAULT_CROPS,
                 height: int = 32) -> None:
    fig, ax = plt.subplots(figsize=(5.5, 3.8))
    shown = [crop for crop in crops if crop.name in table.columns]
    shifts = [crop.shift for crop in shown]
    for _, row in table.iterrows():
        ax.plot(shifts, [row[crop.name] for crop in shown], marker="o", label=row["adapter"])
    widths = sorted({crop.db_columns[1] - crop.db_columns[0] for crop in crops})
    size = "/".join(str(w) for w in widths) + f"x{height}"
    ax.set(xlabel=f"query crop shift (pixels, {size} crops)", ylabel="recall@1", ylim=(0, 1.02), title=title)
    ax.set_xticks(sorted({crop.shift for crop in crops}))
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    _save(fig, path)


def _save(fig, path: Path) -> None:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, metadata={"Software": None})
    plt.close(fig)


#: Characters that Markdown (and the math extensions of common renderers) would interpret.
_MARKDOWN_SPECIAL = re.compile(r"([\\`*_{}\[\]#|$])")


def markdown_escape(text: object) -> str:
    """``text`` as literal Markdown: HTML-significant characters as entities (no raw HTML gets
    through), Markdown's own with a backslash, line breaks as spaces inside table cells."""
    escaped = html.escape(str(text), quote=False)
    return _MARKDOWN_SPECIAL.sub(r"\\\1", escaped)


def _markdown_table(table: pd.DataFrame) -> str:
    cells = table.copy()
    for column in cells.columns:
        if cells[column].dtype == object or pd.api.types.is_string_dtype(cells[column]):
            cells[column] = [markdown_escape(v).replace("\n", " ") if isinstance(v, str) else v
                             for v in cells[column]]
    cells.columns = [markdown_escape(c) for c in cells.columns]
    return cells.to_markdown(index=False, floatfmt=".3f")


def _markdown(title: str, sections: list[Section]) -> str:
    lines = [f"# {markdown_escape(title)}", ""]
    for section in sections:
        lines += [f"## {markdown_escape(section.heading)}", ""]
        if section.text:
            lines += ["\n\n".join(markdown_escape(p) for p in section.text.split("\n\n")), ""]
        if section.table is not None:
            lines += [_markdown_table(section.table), ""]
        if section.figure:
            caption = markdown_escape(section.caption)
            lines += [f"![{caption}]({section.figure})", "", f"*{caption}*", ""]
        lines += [f"- {markdown_escape(note)}" for note in section.notes] + ([""] if section.notes else [])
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


def views_note(bench: Benchmark) -> str:
    """The report's sentence on the viewpoint test's crop-shift series."""
    crops = bench.crop_series()
    if not crops:
        return "Viewpoint test: no crop-shift series."
    height = bench.frames["height"]
    windows = sorted({crop.db_columns for crop in crops})
    shifts = [str(crop.shift) for crop in crops]
    shifted = ", ".join(shifts[:-1]) + f" and {shifts[-1]}" if len(shifts) > 1 else shifts[0]
    if len(windows) == 1:
        (left, right), = windows
        return (f"Viewpoint test: both sides cropped to {right - left}x{height} (database columns {left}..{right - 1}, "
                f"0-based), the query's crop shifted right by {shifted} pixels.")
    return (f"Viewpoint test: {', '.join(crop.name for crop in crops)} (the query's crop shifted right by {shifted} "
            "pixels from the database's).")


def _loop_section(bench: Benchmark, loops: pd.DataFrame) -> Section:
    exclusion = bench.loop_closure["exclusion_frames"]
    has_truth = "auc_pr" in loops.columns
    text = ("A sequence is one traversal, or traversals driven one after the other (a+b: the route revisited in "
            f"another condition). Each frame proposes the most similar earlier frame as a loop closure, ignoring the "
            f"last {exclusion} frames; sweeping a threshold on the distance gives precision and recall. ")
    text += (f"A proposal is correct when the two frames show the same place: {bench.describe_ground_truth()}."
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


def _examples_section(bench: Benchmark) -> list[Section]:
    """The links to the example-match pictures of the definition's ``examples`` (none without it)."""
    from placebench.reporting.examples import example_pictures

    pictures = example_pictures(bench)
    if not pictures:
        return []
    text = (f"For {bench.examples['queries']} queries of each pair of {bench.ranked_protocol()!r} with a true match, "
            "the query frame, the database frame each adapter matched (top-1, full images) and the true database "
            "frame side by side, correct and wrong matches chosen evenly along the route from the ground truth.")
    first = pictures[0]
    return [Section("Example matches", text, figure=first["path"],
                    caption=f"Example matches of {first['label']} on {first['pair']}.",
                    notes=[f"{p['label']} on {p['pair']}: {p['path']}" for p in pictures])]


def _truth_note(metrics: pd.DataFrame, *, protocol: str) -> str:
    """How many queries had unknown truth and database frames no position, over the protocol's pairs."""
    rows = metrics[(metrics["protocol"] == protocol) & (metrics["view"] == FULL)]
    per_pair = rows.drop_duplicates("pair")
    if "n_unknown" not in per_pair.columns:
        return ""
    unknown, known = int(per_pair["n_unknown"].sum()), int(per_pair["n_queries"].sum())
    no_position = int(per_pair.get("n_db_without_position", pd.Series(dtype=float)).fillna(0).sum())
    text = (f"Queries whose truth is unknown (no GPS position: inside a gap of the log): {unknown} of "
            f"{unknown + known} over the pairs, left out of every metric.")
    if no_position:
        text += (f" Database frames without a position: {no_position} over the pairs, left out of the database "
                 "(a match to a frame of unknown place could be neither right nor wrong).")
    return text


def _interval_note(settings: BootstrapSettings) -> str:
    return (f"Figures in brackets are {settings.level:.0%} bootstrap intervals over places: {settings.resamples} "
            f"resamples of blocks of {settings.block_length} consecutive queries (seed {settings.seed}), each pair "
            "resampled on its own (docs/metrics.md).")


#: Folders of a report's outputs whose number depends on the benchmark: one figure per experiment,
#: one table per alternate-frame protocol (each named after it).
EXPERIMENT_FIGURES = "experiments"
PROTOCOL_TABLES = "protocols"
#: Folder of the tables in Garforth and Webb's layout: ``table2-<protocol>.parquet`` per season-pairs
#: protocol, ``table3.parquet`` where the benchmark has alternate-frame splits.
PAPER_TABLES = "paper"


def _table2_sections(bench: Benchmark, metrics: pd.DataFrame, *, intervals: Intervals | None, offset_view: str,
                     offset_text: str, interval_note: str, out_dir: Path) -> list[Section]:
    """One Table 2 section per protocol of condition pairs, its table written to :data:`PAPER_TABLES`."""
    from placebench.pipeline import write_table
    from placebench.reporting.paper import method_groups, table2, table2_display, table2_methods

    groups = method_groups(table2_methods(bench))
    if not groups:
        return []
    several = [method for method, specs in groups.items() if len(specs) > 1]
    sections = []
    for name in bench.protocols:
        protocol = bench.protocol(name)
        if not protocol.rankable:
            continue
        pairs = list(dict.fromkeys(case.pair for case in protocol.cases(bench)))
        table = table2(metrics, protocol=name, pairs=pairs, view=offset_view, groups=groups, intervals=intervals)
        write_table(table, out_dir / PAPER_TABLES / f"table2-{name}.parquet")
        text = (f"Garforth and Webb 2020, Table 2: percentage of the queries that have a correct match whose top-1 "
                f"match lies within D = 2 positions of the correct match, per condition pair of {name!r} "
                f"(database-query), database and query crops offset by {offset_text}. One column per method. "
                + (f"{', '.join(several)}: the best of the variants run ({'; '.join(', '.join(groups[m]) for m in several)}) "
                   "per pair, as the paper takes the best result across descriptor sizes; the cell names the variant. "
                   if several else "")
                + interval_note)
        if table["percent"].isna().any():
            text += (" n/a: no variant of the method has a figure there; top-1 within D is undefined where the "
                     "ground truth names no single correct match for any query (ground truth given as explicit "
                     "pairs) or where the view did not run.")
        sections.append(Section(f"Table 2 layout: {name}", text.strip(), table=table2_display(table)))
    return sections


def _learned_section(bench: Benchmark, metrics: pd.DataFrame, *, labels: dict[str, str], out_dir: Path) -> list[Section]:
    """Where each learned descriptor does not beat the hand-made ones (R@1, full images, every case),
    its table written to :data:`PAPER_TABLES`."""
    from placebench.pipeline import write_table
    from placebench.reporting.paper import learned_against_handmade, learned_and_handmade, learned_summary

    learned, handmade = learned_and_handmade(bench)
    if not learned or not handmade:
        return []
    cases = list(dict.fromkeys((case.protocol, case.pair) for case in bench.cases()))
    table = learned_against_handmade(metrics, learned=learned, handmade=handmade, cases=cases)
    write_table(table, out_dir / PAPER_TABLES / "learned.parquet")
    text = (f"R@1 on the full images of every case: each descriptor learned from the training data "
            f"({', '.join(labels.get(s, s) for s in learned)}) against the hand-made ones "
            f"({', '.join(labels.get(s, s) for s in handmade)}), which learn nothing. "
            + (learned_summary(table, labels=labels) if len(table) else "No case has figures of both."))
    shown = table.assign(**{"learned": [labels.get(s, s) for s in table["learned"]],
                            "best hand-made": [labels.get(s, s) for s in table["best hand-made"]],
                            "beats every hand-made": ["yes" if b else "no" for b in table["beats every hand-made"]],
                            "not beaten by it": [", ".join(labels.get(n, n) for n in names.split(", ") if n)
                                                 for names in table["not beaten by it"]]})
    return [Section("Learned against hand-made descriptors", text, table=_display(shown))]


def _table3_sections(bench: Benchmark, metrics: pd.DataFrame, *, intervals: Intervals | None, labels: dict[str, str],
                     source_fps: dict[str, float] | None, interval_note: str, out_dir: Path) -> list[Section]:
    """The Table 3 section of the alternate-frame splits, its table written to :data:`PAPER_TABLES`."""
    from placebench.pipeline import write_table
    from placebench.reporting.paper import table3

    table = table3(bench, metrics, intervals=intervals, source_fps=source_fps, labels=labels)
    if table.empty:
        return []
    write_table(table, out_dir / PAPER_TABLES / "table3.parquet")
    shown = _display(table, percent=True)
    shown["step (frames)"] = ["n/a" if pd.isna(v) else str(int(v)) for v in table["step (frames)"]]
    text = ("Garforth and Webb 2020, Table 3: each traversal split into database (frames k·step) and query (frames "
            "k·step + offset), the offset a fraction of the step; percentage of queries whose top-1 match lies within "
            "D = 2 database positions of the query's own k, on the full images, for every adapter that ran. The step "
            "is in frames at the split's rate (native: every source frame). " + interval_note)
    return [Section("Table 3 layout: alternate-frame split", text.strip(), table=shown)]


def render_report(bench: Benchmark, metrics: pd.DataFrame, curves: pd.DataFrame, *, provenance: dict,
                  out_dir: str | Path, loops: pd.DataFrame | None = None,
                  extra_sections: list[Section] | None = None, queries: pd.DataFrame | None = None,
                  models: dict[str, dict] | None = None, source_fps: dict[str, float] | None = None) -> None:
    """Write ``report.md``, ``report.html``, the tables (CSV and Parquet) and figures into ``out_dir`` (the
    figures of the experiments in its folder :data:`EXPERIMENT_FIGURES`, the tables of alternate-frame
    protocols in :data:`PROTOCOL_TABLES`, the tables in the paper's layout in :data:`PAPER_TABLES`;
    ``comparisons.csv`` with ``queries``).

    With ``queries`` (the per-query outcomes) the figures get bootstrap intervals and the leaderboard
    paired tests, with the benchmark's ``statistics`` settings. ``models``: describer -> the
    ``model.json`` provenance of its fit job (:func:`placebench.reporting.paper.read_models`), for the
    section on what each learned component was trained on. ``source_fps``: traversal -> its video's
    frame rate, for the step in frames of an alternate split given in seconds at the native rate.
    """
    from placebench.pipeline import write_table

    out_dir = Path(out_dir)
    for folder in (EXPERIMENT_FIGURES, PROTOCOL_TABLES, PAPER_TABLES):
        (out_dir / folder).mkdir(parents=True, exist_ok=True)
    protocol = bench.ranked_protocol()
    settings = BootstrapSettings(**bench.statistics)
    intervals = Intervals(queries, settings=settings) if queries is not None else None
    labels = dict(zip(metrics["adapter"], metrics["label"]))
    series = bench.crop_series()
    board, unranked = leaderboard(metrics, protocol=protocol, adapters=list(bench.adapter_outputs),
                                  intervals=intervals, crops=series)
    crops = crop_shift_table(metrics, protocol=protocol, crops=series)
    ranked_pairs = sorted(metrics[metrics["protocol"] == protocol]["pair"].unique())
    comparisons = None
    if intervals is not None:
        comparisons = paired_comparisons(board, intervals, protocol=protocol, pairs=ranked_pairs)
        if not board.empty:
            board = _with_next_rank(board, comparisons)
    view_text = views_note(bench)
    interval_note = _interval_note(settings) if intervals is not None else ""
    sections = [
        Section("About this benchmark", f"{bench.description.strip()}\n\nDataset: {bench.dataset}. "
                f"Frames: {bench.frames['width']}x{bench.frames['height']} grey at {bench.frames['fps']:g} fps. "
                f"Ground truth: {bench.describe_ground_truth()}. {view_text}"),
        Section(
            "Leaderboard",
            f"Protocol {protocol!r} ({bench.protocol(protocol).describe(bench)}) Metrics are means over the pairs, on the full "
            "images; adapters are ranked by AUC-PR (step integration of the precision-recall curve swept over each "
            "adapter's score). R@N is recall@N: a true match among the N best-ranked database images. "
            f"{SEQUENCE_NOTE} R@1 crop sS is recall@1 in the viewpoint test with shift S. An adapter without every "
            f"crop result is not ranked. {interval_note}"
            + (f" 'differs from next': whether the adapter's AUC-PR differs from the next-ranked one's at "
               f"{settings.alpha:.0%} (paired bootstrap, Holm's correction over every pair of adapters; "
               "see Paired comparisons)." if comparisons is not None and not board.empty else "")
            + (f"\n\n{_truth_note(metrics, protocol=protocol)}" if _truth_note(metrics, protocol=protocol) else ""),
            table=_display(board) if not board.empty else board,
        ),
    ]
    if comparisons is not None and len(comparisons):
        shown = comparisons.copy()
        shown["adapter"] = shown["adapter"].map(labels)
        shown["other"] = shown["other"].map(labels)
        shown["significant"] = shown["significant"].map({True: "yes", False: "no"})
        shown = shown.rename(columns={"difference": "AUC-PR difference"})
        sections.append(Section(
            "Paired comparisons",
            f"Every two ranked adapters on the same queries of {protocol!r}: the difference of their AUC-PR (full "
            f"images, mean over the pairs), its two-sided p-value from the paired block bootstrap (the same "
            f"resamples for both adapters), and the p-value after Holm's correction over all "
            f"{len(comparisons)} comparisons; significant when that is below {settings.alpha:g}.",
            table=shown,
        ))
    if queries is not None and {"near_black", "stationary", "segment"} <= set(queries.columns):
        from placebench.evaluation.conditions import NEAR_BLACK_MEAN, SEGMENTS, STATIONARY_DIFFERENCE

        by_condition, by_segment = condition_tables(queries, protocol=protocol,
                                                    adapters=list(bench.adapter_outputs), labels=labels)
        sections.append(Section(
            "Where methods fail",
            f"Recall@1 on the full images of {protocol!r}, the queries of its pairs pooled, by condition of the query "
            f"frame: near-black (mean grey level below {NEAR_BLACK_MEAN:g} of 255: tunnels, night, a fade from "
            f"black), stationary (within {STATIONARY_DIFFERENCE:g} grey levels, mean absolute difference, of the "
            "previous or the next query frame: the camera stood still, as at a station stop, and many frames show "
            "the same view), and the other queries; n counts the queries with a true match in each. Then recall@1 "
            f"per segment of the route: the queries of each pair cut into {SEGMENTS} runs of equal length, in "
            "their order. These breakdowns have no intervals; subsets can be small.",
            table=_display(by_condition),
        ))
        sections.append(Section("Where methods fail: along the route", "", table=_display(by_segment)))
    if unranked:
        sections.append(Section("Not ranked", "These adapters lack viewpoint-test results and are not ranked.",
                                notes=[f"{a}: missing {', '.join(v)}" for a, v in sorted(unranked.items())]))
    _crop_figure(crops, path=out_dir / "crop_shift.png", title=f"{bench.name}: viewpoint test ({protocol})",
                 crops=series, height=bench.frames["height"])
    crops_shown = crops
    if intervals is not None:
        crops_shown = _per_view_table(metrics, protocol=protocol, pairs=ranked_pairs, intervals=intervals,
                                      crops=series)
    sections.append(Section("Viewpoint test", f"Recall@1 per view, mean over the pairs of {protocol!r}. {view_text} "
                            f"{interval_note}",
                            table=_display(crops_shown), figure="crop_shift.png",
                            caption=f"Recall@1 against the query crop shift, {bench.title}, protocol {protocol}."))
    _pr_figure(curves, protocol=protocol, path=out_dir / "pr.png", title=f"{bench.name}: precision-recall ({protocol})")
    sections.append(Section("Precision-recall", "", figure="pr.png",
                            caption=f"Precision against recall on the full images for every pair of {protocol!r}, "
                                    f"{bench.title}; one curve per adapter."))
    for name, spec in bench.experiments.items():
        adapters = [output_name(a) for a in spec["adapters"]]
        figure = f"{EXPERIMENT_FIGURES}/{name}.png"
        _pr_figure(curves, protocol=protocol, path=out_dir / figure, adapters=adapters,
                   title=f"{bench.name}: {spec['title']}")
        section = Section(
            f"Experiment: {spec['title']}",
            f"{spec.get('description', '').strip()} Protocol {protocol!r}, means over its pairs; "
            f"R@1 crop sS is recall@1 in the viewpoint test with shift S. {interval_note}",
            table=_display(experiment_table(metrics, protocol=protocol, adapters=adapters, intervals=intervals,
                                            crops=series)),
            figure=figure,
            caption=f"Precision against recall on the full images, {spec['title'].lower()}, {bench.title}.",
        )
        if "claim" in spec:
            section.notes.append(check_claim(spec["claim"], metrics, protocol=protocol, pairs=ranked_pairs,
                                             intervals=intervals, labels=labels))
        sections.append(section)
    offset = bench.offset_view()
    offset_text = (f"{bench.views[offset.name].offset:.0%} of the image width (the {offset.name} view)" if offset
                   else "a fraction of the image width, and this benchmark's viewpoint test has no offset view")
    sections.append(Section(
        "Lowry and Andreasson protocol",
        f"For each query the top-1 database image is correct when it lies within D = 2 positions of *the* correct "
        "match: the frame-synchronised counterpart, or for ground truth by position the database frame nearest the "
        f"query (Lowry and Andreasson's rule as quoted by Garforth and Webb 2020, §3.3.2). Database and query crops "
        f"are offset from one another by {offset_text}. Percentage of the queries that "
        f"have a correct match that are correct, per pair of {protocol!r}. {interval_note}\n\n"
        "These figures follow the strict rule. Earlier versions of this report counted a match within D of *any* "
        "true match, which adds D to the ground truth's own tolerance (on Nordland, true matches ±1 position, an "
        "effective D of 3) and gave higher percentages. Ground truth given as explicit pairs names no single correct "
        "match, so the figure is n/a there.",
        table=_display(lowry_andreasson_table(metrics, protocol=protocol, intervals=intervals,
                                             offset_view=offset.name if offset else OFFSET40), percent=True),
    ))
    sections += _table2_sections(bench, metrics, intervals=intervals, offset_view=offset.name if offset else OFFSET40,
                                 offset_text=offset_text, interval_note=interval_note, out_dir=out_dir)
    for name in bench.protocols:
        heading, text, table, own = bench.protocol(name).report_table(bench, metrics, intervals=intervals,
                                                                      interval_note=interval_note)
        sections.append(Section(heading, text, table=_display(table, percent=True) if own else _display(table)))
        if own:
            write_table(table, out_dir / PROTOCOL_TABLES / f"{name}.parquet")
    sections += _table3_sections(bench, metrics, intervals=intervals, labels=labels, source_fps=source_fps,
                                 interval_note=interval_note, out_dir=out_dir)
    sections += _learned_section(bench, metrics, labels=labels, out_dir=out_dir)
    if loops is not None and not loops.empty:
        sections.append(_loop_section(bench, loops))
    sections.extend(_examples_section(bench))
    sections.extend(extra_sections or [])
    if models:
        from placebench.reporting.paper import trained_on

        trained, trained_text = trained_on(bench, models, labels=labels)
        sections.append(Section("Trained on", trained_text, table=trained))
    sections.append(Section(
        "Provenance",
        f"git commit {provenance['git_commit']}; benchmark definition {bench.source}; bootstrap and paired tests "
        f"{json.dumps(provenance.get('statistics', {}), sort_keys=True)}.",
        notes=[f"adapter {labels.get(a, a)}: {json.dumps(p, sort_keys=True)}" for a, p in
               sorted(provenance["adapters"].items())]
        + [f"input {name}: sha256 {digest}" for name, digest in sorted(provenance["inputs"].items())]
        + [f"{pkg} {version}" for pkg, version in sorted(provenance["packages"].items())],
    ))
    write_table(board, out_dir / "leaderboard.parquet")
    write_table(crops, out_dir / "crop_shift.parquet")
    tables = [("leaderboard", board), ("crop_shift", crops)]
    if comparisons is not None:
        tables.append(("comparisons", comparisons))
    for stem, table in tables:
        with atomic_path(out_dir / f"{stem}.csv") as tmp:
            table.to_csv(tmp, index=False, float_format="%.6g")
    write_json(provenance, out_dir / "provenance.json")
    title = f"placebench report: {bench.title}"
    write_text(_markdown(title, sections), out_dir / "report.md")
    write_text(_html(title, sections), out_dir / "report.html")
