"""The report's tables in the layout of Garforth and Webb (2020), and what each learned component was trained on.

- **Table 2 layout** (:func:`table2`): per condition pair of a season-pairs protocol (rows), the
  percentage of queries whose top-1 match lies within D = 2 positions of the correct match
  (``top1_within_2``) under the offset view, one column per method. A method is an adapter
  class; where the table names several of its variants (descriptor sizes: ``vlad-k16``,
  ``vlad``, ``vlad-k256``) each pair takes the best of them, as the paper takes "the best result
  across descriptor sizes", and the cell names the variant chosen.
- **Table 3 layout** (:func:`table3`): the alternate-frame splits, one row per split and adapter
  (every adapter that ran, sequence methods included), the step in frames, then one column per
  offset, on the full images.
- **Trained on** (:func:`trained_on`): the training traversals and frame counts of every fitted
  describer, from its fit job's ``model.json``.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path

import pandas as pd

from placebench.errors import InputError
from placebench.protocols.views import FULL

METRIC = "top1_within_2"


def is_single_image(spec: str) -> bool:
    """True for a single-image (distance) adapter variant: a descriptor whose search is nearest-neighbour."""
    from placebench.adapters import DescriptorAdapter, NearestSearch
    from placebench.adapters.registry import inner_spec, make_adapter

    if inner_spec(spec) is not None:
        return False
    adapter = make_adapter(spec)
    return isinstance(adapter, DescriptorAdapter) and isinstance(adapter.search, NearestSearch)


def table2_methods(bench) -> list[str]:
    """The adapter variants of Table 2, in definition order: ``tables.table2.methods`` of the
    definition, by default every single-image adapter of the benchmark."""
    named = bench.tables.get("table2", {}).get("methods")
    if named is not None:
        return list(named)
    return [spec for spec in bench.adapters if is_single_image(spec)]


def method_groups(specs: list[str]) -> dict[str, list[str]]:
    """Method label -> its variants among ``specs`` (in their order), grouped by adapter class
    (:func:`placebench.adapters.registry.variants`); methods in order of their first variant."""
    from placebench.adapters.registry import variants

    table = variants()
    groups: dict[type, list[str]] = {}
    for spec in specs:
        groups.setdefault(table[spec][0], []).append(spec)
    labels = [cls.label for cls in groups]
    return {(cls.label if labels.count(cls.label) == 1 else f"{cls.label} ({cls.name})"): found
            for cls, found in groups.items()}


def table2(metrics: pd.DataFrame, *, protocol: str, pairs: list[str], view: str, groups: Mapping[str, list[str]],
           intervals=None) -> pd.DataFrame:
    """Percentage of queries correct within D = 2, per pair and method: the best of the method's variants.

    Parameters
    ----------
    metrics : one row per (protocol, pair, adapter, view) with ``top1_within_2``.
    pairs : the protocol's pairs, in the table's order.
    view : the offset view (``offset40``).
    groups : method -> its variants (:func:`method_groups`).
    intervals : where given (:class:`placebench.reporting.report.Intervals`), the interval of the chosen variant.

    Returns
    -------
    One row per (pair, method): ``pair``, ``method``, ``variant`` (the variant with the highest
    percentage, the first listed on a tie; missing where no variant has a figure), ``variants``
    (how many were compared), ``percent``, ``percent lo``, ``percent hi`` (NaN where none).
    """
    from placebench.adapters.registry import output_name

    rows = metrics[(metrics["protocol"] == protocol) & (metrics["view"] == view)]
    value = {(r.pair, r.adapter): 100 * float(getattr(r, METRIC)) for r in rows.itertuples() if hasattr(r, METRIC)}
    entries = []
    for pair in pairs:
        for method, specs in groups.items():
            found = [(value[(pair, output_name(s))], output_name(s)) for s in specs
                     if not pd.isna(value.get((pair, output_name(s)), float("nan")))]
            best = max(found, key=lambda item: item[0]) if found else None  # max keeps the first on a tie
            low = high = float("nan")
            if best is not None and intervals is not None:
                low, high = (100 * b for b in intervals.interval(protocol, [pair], best[1], view, METRIC))
            entries.append({"pair": pair, "method": method, "variant": best[1] if best else None,
                            "variants": len(specs), "percent": best[0] if best else float("nan"),
                            "percent lo": low, "percent hi": high})
    return pd.DataFrame(entries, columns=["pair", "method", "variant", "variants", "percent", "percent lo",
                                          "percent hi"])


def table2_display(long: pd.DataFrame) -> pd.DataFrame:
    """Rows pairs, columns methods; each cell ``37.0 [33.1, 41.2]`` and, where the method has several
    variants, the one chosen: ``37.0 [33.1, 41.2] (vlad-k256)``; n/a where no variant has a figure."""
    from placebench.evaluation.stats import format_interval

    cells: dict[str, dict[str, str]] = {}
    for row in long.to_dict("records"):
        if pd.isna(row["percent"]):
            text = "n/a"
        elif pd.isna(row["percent lo"]):
            text = f"{row['percent']:.1f}"
        else:
            text = format_interval(row["percent"], row["percent lo"], row["percent hi"], digits=1, interval_digits=1)
        if row["variants"] > 1 and not pd.isna(row["percent"]):
            text += f" ({row['variant']})"
        cells.setdefault(row["pair"], {"pair": row["pair"]})[row["method"]] = text
    return pd.DataFrame(list(cells.values()))


def split_step(bench, case, *, source_fps: float | None) -> int | None:
    """The alternate split's step in frames at the case's rate; None where it cannot be known
    (``step_s`` at the native rate of a video whose frame rate was not given)."""
    from placebench.protocols.alternate_split import alternate_step
    from placebench.protocols.benchmark import fps_of

    rate = fps_of(case.rate)
    if case.step_frames is None and (rate if rate is not None else source_fps) is None:
        return None
    return alternate_step(case, rate=rate if rate is not None else source_fps, source=bench.source)


def table3(bench, metrics: pd.DataFrame, *, intervals=None, source_fps: Mapping[str, float] | None = None,
           labels: Mapping[str, str]) -> pd.DataFrame:
    """Percentage correct (top-1 within D = 2 of the query's own k) of every alternate-frame split.

    Returns
    -------
    One row per (split protocol, adapter that ran on it), adapters in definition order: ``split``
    (the traversal), ``rate``, ``step (frames)`` (Int64, NA where unknown), ``adapter`` (label),
    then one column per offset (``1/6`` .. ``5/6``, in order) with ``lo``/``hi`` columns where
    ``intervals`` are given; NaN for an offset the split does not run.
    """
    source_fps = source_fps or {}
    protocols = [name for name in bench.protocols if bench.protocols[name]["kind"] == "alternate_split"]
    offsets = sorted({case.offset for name in protocols for case in bench.protocol(name).cases(bench)})
    entries = []
    for name in protocols:
        cases = bench.protocol(name).cases(bench)
        first = cases[0]
        step = split_step(bench, first, source_fps=source_fps.get(first.db_traversal))
        rows = metrics[(metrics["protocol"] == name) & (metrics["view"] == FULL)]
        for adapter in [a for a in bench.adapter_outputs if a in set(rows["adapter"])]:
            entry = {"split": first.db_traversal, "rate": first.rate, "step (frames)": step,
                     "adapter": labels.get(adapter, adapter)}
            for offset in offsets:
                column = str(offset)
                case = next((c for c in cases if c.offset == offset), None)
                mine = rows[(rows["adapter"] == adapter) & (rows["pair"] == (case.pair if case else None))]
                entry[column] = 100 * float(mine[METRIC].mean()) if len(mine) else float("nan")
                if intervals is not None:
                    low, high = (intervals.interval(name, [case.pair], adapter, FULL, METRIC) if case
                                 else (float("nan"), float("nan")))
                    entry[f"{column} lo"], entry[f"{column} hi"] = 100 * low, 100 * high
            entries.append(entry)
    columns = ["split", "rate", "step (frames)", "adapter"]
    table = pd.DataFrame(entries, columns=columns + [c for o in offsets for c in
                                                      ([str(o)] + ([f"{o} lo", f"{o} hi"] if intervals is not None
                                                                   else []))])
    table["step (frames)"] = table["step (frames)"].astype("Int64")
    return table


def read_models(folders: list[str | Path]) -> dict[str, dict]:
    """Describer -> the ``model.json`` provenance of its fit job, from the model ``folders``."""
    from placebench.adapters.fit import MODEL_FILE

    models = {}
    for folder in folders:
        path = Path(folder) / MODEL_FILE
        try:
            record = json.loads(path.read_text())
            models[record["describer"]] = {**record, "path": str(path)}
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise InputError(path, f"is not a fitted model's provenance ({exc})") from None
    return models


def trained_on(bench, models: Mapping[str, dict], *, labels: Mapping[str, str]) -> tuple[pd.DataFrame, str]:
    """(one row per fitted describer and training traversal: the describer, the adapters that use
    it, the training set, its dataset, the traversal, its frames and the frame table they came from; a sentence
    on the query traversals). The fit job reads the training traversals in the definition's order,
    so ``model.json``'s training entries are matched to them in that order.

    Raises
    ------
    InputError
        naming a ``model.json`` whose training frames are not the definition's training traversals.
    """
    from placebench.adapters.features import describer_name

    training = bench.training or {"name": "", "traversals": []}
    dataset = training.get("dataset") or bench.dataset  # training data may come from another dataset
    rows = []
    for describer, record in sorted(models.items()):
        used = [labels.get(a, a) for spec, a in zip(bench.adapters, bench.adapter_outputs)
                if describer_name(spec) == describer]
        entries = record.get("training", [])
        if len(entries) != len(training["traversals"]):
            raise InputError(record["path"], f"holds {len(entries)} training frame table(s); the definition "
                                             f"{bench.source} names {len(training['traversals'])} training "
                                             f"traversal(s) ({', '.join(training['traversals'])})")
        for traversal, entry in zip(training["traversals"], entries):
            rows.append({"learned component": labels.get(describer, describer), "used by": ", ".join(used),
                         "training set": training["name"], "dataset": dataset, "traversal": traversal,
                         "rate": training.get("rate", ""),
                         "frames": int(entry["n_frames"]), "frame table": entry["frames"],
                         "pixels sha256": entry["frames_sha256"]})
    queried = sorted({case.query_traversal for case in bench.cases()})
    overlap = sorted(set(training["traversals"]) & set(queried))
    first = next(iter(models.values()), {})
    total = sum(int(entry["n_frames"]) for entry in first.get("training", []))
    text = (f"Each learned component was fitted once, on the training set {training['name']!r}: "
            f"{', '.join(training['traversals'])} of dataset {dataset} ({total} frames at {training.get('rate', '')}), "
            "and every describe "
            f"job used that model. The cases query {', '.join(queried)}; "
            + ("no query traversal was used for training." if not overlap else
               f"the training traversal(s) {', '.join(overlap)} ARE queried by a case."))
    return pd.DataFrame(rows), text


def learned_and_handmade(bench) -> tuple[list[str], list[str]]:
    """(the single-image adapter variants that learn from training data, those that do not), in
    the definition's order."""
    from placebench.adapters.registry import make_adapter

    single = [spec for spec in bench.adapters if is_single_image(spec)]
    learned = [spec for spec in single if make_adapter(spec).fits]
    return learned, [spec for spec in single if spec not in learned]


def learned_against_handmade(metrics: pd.DataFrame, *, learned: list[str], handmade: list[str],
                             cases: list[tuple[str, str]], view: str = FULL) -> pd.DataFrame:
    """Where each learned descriptor does and does not beat the hand-made ones, by R@1 on ``view``.

    Parameters
    ----------
    metrics : one row per (protocol, pair, adapter, view) with ``recall_at_1``.
    learned, handmade : adapter variants (:func:`learned_and_handmade`).
    cases : (protocol, pair) of every case, in the table's order.

    Returns
    -------
    One row per case and learned variant that has a figure there: ``protocol``, ``pair``,
    ``learned`` (the variant), ``R@1``, ``best hand-made`` (the hand-made variant with the highest
    R@1, the first listed on a tie), ``its R@1``, ``beats every hand-made`` (True where the learned
    R@1 is strictly higher than every hand-made one with a figure) and ``not beaten by it`` (the
    hand-made variants whose R@1 it does not exceed, comma-separated).
    """
    from placebench.adapters.registry import output_name

    rows = metrics[metrics["view"] == view]
    value = {(r.protocol, r.pair, r.adapter): float(r.recall_at_1) for r in rows.itertuples()
             if not pd.isna(r.recall_at_1)}
    entries = []
    for protocol, pair in cases:
        others = [(spec, value[(protocol, pair, output_name(spec))]) for spec in handmade
                  if (protocol, pair, output_name(spec)) in value]
        for spec in learned:
            mine = value.get((protocol, pair, output_name(spec)))
            if mine is None or not others:
                continue
            best = max(others, key=lambda item: item[1])  # max keeps the first on a tie
            unbeaten = [other for other, theirs in others if mine <= theirs]
            entries.append({"protocol": protocol, "pair": pair, "learned": spec, "R@1": mine,
                            "best hand-made": best[0], "its R@1": best[1], "beats every hand-made": not unbeaten,
                            "not beaten by it": ", ".join(unbeaten)})
    return pd.DataFrame(entries, columns=["protocol", "pair", "learned", "R@1", "best hand-made", "its R@1",
                                          "beats every hand-made", "not beaten by it"])


def learned_summary(table: pd.DataFrame, *, labels: Mapping[str, str]) -> str:
    """Per learned variant, on how many cases it beats every hand-made descriptor and which cases it does not."""
    sentences = []
    for spec, rows in table.groupby("learned", sort=False):
        losing = rows[~rows["beats every hand-made"]]
        sentence = (f"{labels.get(spec, spec)} has a higher R@1 than every hand-made descriptor on "
                    f"{len(rows) - len(losing)} of {len(rows)} cases")
        if len(losing):
            sentence += "; it does not on " + "; ".join(
                f"{r['protocol']}/{r['pair']} ({r['R@1']:.3f}, not above "
                f"{', '.join(labels.get(name, name) for name in r['not beaten by it'].split(', '))})"
                for r in losing.to_dict("records"))
        sentences.append(sentence + ".")
    return " ".join(sentences)
