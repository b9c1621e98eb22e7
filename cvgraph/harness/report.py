"""What ``cvgraph compare`` prints: its tables as text, its ``--json`` summary."""

from __future__ import annotations

from .metrics import METRIC_KEYS


def compare_json(result: dict, wall: float, start: str) -> dict:
    """The ``--json`` summary of a comparison."""
    keep = ("method", "split", "runs", *METRIC_KEYS)
    return {
        "metrics": [{k: r[k] for k in keep if k in r} for r in result["metrics"]],
        "out": result["out"],
        "wall_s": wall,
        "start": start,
        "dataset": result["dataset"],
        "evidence": result["evidence"],
    }


def factorial_table(result: dict, key: str = "mean_error") -> list[str]:
    """Estimators as rows, measurement models as columns, one cell per split
    (``key`` averaged over the runs); empty unless the comparison holds at
    least two estimators and two models, each estimator with every model (the
    IMU graph excepted: it takes only some)."""
    specs = result.get("method_specs", {})
    cells = {}
    for label, spec in specs.items():
        estimator, sep, model = spec.partition(":")
        if sep:
            cells.setdefault((estimator, model), label)
    estimators = list(dict.fromkeys(e for e, _ in cells))
    models = list(dict.fromkeys(m for _, m in cells))
    full = all((e, m) in cells for e in estimators for m in models)
    # (the IMU graph takes only some models: its row may have gaps)
    full = full or all(
        (e, m) in cells for e in estimators if e != "imu" for m in models
    )
    if len(estimators) < 2 or len(models) < 2 or not full:
        return []
    by = {(r["method"], r["split"]): r for r in result["metrics"]}
    splits = result["splits"]
    lines = [
        f"Estimator × measurement model: {key}, m ({' / '.join(splits)})",
        "| estimator | " + " | ".join(models) + " |",
        "|---|" + "---:|" * len(models),
    ]
    for e in estimators:
        row = []
        for m in models:
            label = cells.get((e, m))
            row.append(
                "—"
                if label is None
                else " / ".join(f"{by[(label, s)][key]:.2f}" for s in splits)
            )
        lines.append(f"| {e} | " + " | ".join(row) + " |")
    return lines


def global_start_table(result: dict) -> list[str]:
    """How the global start converged: per method and split, over the runs."""

    def num(r: dict, key: str, fmt: str) -> str:
        return format(r[key], fmt) if key in r else "—"

    lines = [
        "Global start (steps / metres until converged: mean over the runs that did)",
        "| method | split | steps | metres | never | within 100 steps | error after |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for r in result["metrics"]:
        lines.append(
            f"| {r['method']} | {r['split']} | {num(r, 'start_steps', '.1f')} "
            f"| {num(r, 'start_metres', '.0f')} | {num(r, 'start_never', '.2f')} "
            f"| {num(r, 'start_within_100', '.2f')} "
            f"| {num(r, 'error_after_start', '.2f')} |"
        )
    return lines


def compare_tables(result: dict, wall: float) -> str:
    """The printed tables of ``cvgraph compare``: error, evidence, consistency."""
    lines: list[str] = []
    add = lines.append
    splits = result["splits"]
    by = {(r["method"], r["split"]): r for r in result["metrics"]}
    runs = result["metrics"][0]["runs"]
    add(f"Localisation error, m (mean ± std over steps, averaged over {runs} runs)")
    head = "| method | " + " | ".join(
        f"{s} ({by[(result['methods'][0], s)]['n_steps']} steps)" for s in splits
    )
    add(head + " |")
    add("|---|" + "---:|" * len(splits))
    for m in result["methods"]:
        cells = [
            f"{by[(m, s)]['mean_error']:.2f} ± {by[(m, s)]['std_error']:.2f}"
            for s in splits
        ]
        add(f"| {m} | " + " | ".join(cells) + " |")
    add("")
    grid = factorial_table(result)
    if grid:
        lines.extend([*grid, ""])
    add(f"Evidence (evidence.database = {result['dataset']['database']})")
    add(
        "| split | database | recall@1 % / 10 % | fix within 10 / 25 / 50 m "
        "| median fix error | longest run > 25 m |"
    )
    add("|---|---:|---:|---:|---:|---:|")
    for s in splits:
        e = result["evidence"][s]
        add(
            f"| {s} | {e['n_aerial']} images "
            f"| {e['recall_top1pct']:.3f} / {e['recall_top10pct']:.3f} "
            f"| {e['fix_within_10m']:.2f} / {e['fix_within_25m']:.2f} / "
            f"{e['fix_within_50m']:.2f} | {e['median_fix_error']:.1f} m "
            f"| {e['longest_bad_run']} steps |"
        )
    add("")
    add("Consistency and speed")
    add(
        "| method | split | inside ±3σ x / y | NEES ≤ 5.99 (share of steps) "
        "| median NEES | within 5 / 10 / 25 m | ms/step |"
    )
    add("|---|---|---:|---:|---:|---:|---:|")
    for m in result["methods"]:
        for s in splits:
            r = by[(m, s)]
            band = f"{r['within_3sigma_x']:.3f} / {r['within_3sigma_y']:.3f}"
            near = (
                f"{r['within_5m']:.2f} / {r['within_10m']:.2f} / {r['within_25m']:.2f}"
            )
            nees = f"{r['nees_within_95']:.3f} | {r['median_nees']:.3g}"
            add(f"| {m} | {s} | {band} | {nees} | {near} | {r['step_ms']:.2f} |")
    add("")
    if result.get("start") == "global":
        lines.extend([*global_start_table(result), ""])
    add(f"results: {result['out']}  ({wall:.0f} s)")
    return "\n".join(lines)
