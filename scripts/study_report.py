#!/usr/bin/env python3
"""docs/results.md and its figures, from the study's logs alone (their `analyze` tables).

Called by the workflow's `results` target (pipelines/Snakefile), which first runs the ensemble
(one specimen per seed, the four cases on each) and the single-seed experiments:

    python3 scripts/study_report.py results/study --seeds 2017 2018 ... --experiments NAME ... \
        --out docs/results.md --figures docs/figures/study

Every number in the report is computed here from the run folders; nothing is typed in by hand
except the study's own values (Liu, Wang & Shen 2017), which are marked as the study's.
"""

import argparse
import json
import math
import os
import platform
import tomllib
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import polars as pl  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
CASES = ["200kpa_crushable", "200kpa_uncrushable", "400kpa_crushable", "400kpa_uncrushable"]
LABEL = {
    "200kpa_crushable": "200 kPa crushable",
    "200kpa_uncrushable": "200 kPa uncrushable",
    "400kpa_crushable": "400 kPa crushable",
    "400kpa_uncrushable": "400 kPa uncrushable",
}
COLOUR = {
    "200kpa_crushable": "tab:blue",
    "200kpa_uncrushable": "tab:cyan",
    "400kpa_crushable": "tab:red",
    "400kpa_uncrushable": "tab:orange",
}
# The study's values (its text and figures), the only numbers not computed here.
STUDY = {
    "particles_start": 1650,
    "particles_end": {"200": 2329, "400": 2476},
    "breakage_end": {"200": 0.0114, "400": 0.0482},
}
GAMMA_GRID = [k * 0.0025 for k in range(0, 141)]
# The late window over which the uncrushable runs' void ratio is their critical state.
LATE = (0.25, 0.35)
# A breakage is "at the boundary" when the parent's centre is within this many d50 of a side wall.
NEAR_D50 = 2.0


# ---- reading one run --------------------------------------------------------------------------


def table(run, name):
    p = Path(run) / "analysis" / f"{name}.parquet"
    return pl.read_parquet(p) if p.exists() else None


def interp(xs, ys, x):
    """Linear interpolation of sorted xs; None outside."""
    if not xs or x < xs[0] or x > xs[-1]:
        return None
    lo, hi = 0, len(xs) - 1
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if xs[mid] <= x:
            lo = mid
        else:
            hi = mid
    if xs[hi] == xs[lo]:
        return ys[lo]
    t = (x - xs[lo]) / (xs[hi] - xs[lo])
    return ys[lo] + t * (ys[hi] - ys[lo])


def box_of_specimen():
    scene = tomllib.loads((ROOT / "examples/specimen.toml").read_text())
    return scene["specimen"]["box_m"]


def boundary_offsets(walls):
    """The rings' and cap's displacements at every wall sample: (sorted steps, {step: {name: (dx, dy)}})."""
    rings = walls.filter(pl.col("name").str.starts_with("ring_") | (pl.col("name") == "cap"))
    out = {}
    for (step,), g in rings.group_by(["step"], maintain_order=True):
        out[step] = {r["name"]: (r["displacement_x_m"], r["displacement_y_m"]) for r in g.iter_rows(named=True)}
    return sorted(out), out


def event_locations(run, d50_m):
    """(near, inside, events) of the run's breakages: near when the parent's centre is within
    NEAR_D50 · d50 of the left or right inner face at its height, at the event's step."""
    ev = table(run, "breakage_events")
    walls = table(run, "walls")
    if ev is None or ev.height == 0 or walls is None:
        return 0, 0, []
    x0, y0, x1, y1 = box_of_specimen()
    steps, at = boundary_offsets(walls)
    n_rings = sum(1 for k in at[steps[0]] if k.startswith("ring_"))
    base_top = y0 + 0.07
    rows = []
    near = inside = 0
    for e in ev.iter_rows(named=True):
        # The last wall sample at or before the event.
        k = max((s for s in steps if s <= e["step"]), default=steps[0])
        w = at[k]
        cap_dx, cap_dy = w["cap"]
        top_bottom = y1 + cap_dy - 0.07
        y = e["parent_y_m"]
        if y <= base_top:
            dx = 0.0
        elif y >= top_bottom:
            dx = cap_dx
        else:
            i = min(n_rings - 1, int((y - base_top) / (top_bottom - base_top) * n_rings))
            dx = w[f"ring_{i + 1}"][0]
        left = e["parent_x_m"] - (x0 + dx)
        right = (x1 + dx) - e["parent_x_m"]
        is_near = min(left, right) <= NEAR_D50 * d50_m
        near += is_near
        inside += not is_near
        rows.append((left, y - y0, is_near, e["sim_time_s"]))
    return near, inside, rows


def read_run(run):
    run = Path(run)
    m = table(run, "macro")
    if m is None:
        return None
    info = table(run, "run").row(0, named=True)
    timing = json.loads((run / "timing.json").read_text()) if (run / "timing.json").exists() else {}
    cons = m.filter(pl.col("stage") == "consolidate")
    shear = m.filter(pl.col("shear_strain").is_not_null()).sort("step")
    r = {
        "run": run,
        "status": info["status"],
        "message": info["message"],
        "final_step": info["final_step"],
        "n0": m["particle_count"][0],
        "n_cons": cons["particle_count"][-1] if cons.height else None,
        "n_end": m["particle_count"][-1],
        "e_cons": cons["void_ratio"][-1] if cons.height else None,
        "sigma_cons_pa": cons["vertical_stress_pa"][-1] if cons.height else None,
        "wall_s": timing.get("wall_s"),
        "steps": timing.get("steps"),
        "dt_min_s": m["dt_s"].min(),
        "max_overlap": m["max_overlap_ratio"].max(),
        "max_overlap_shear": shear["max_overlap_ratio"].max() if shear.height else None,
        "d50_start_m": m["d50_m"][0],
        "relax_ev_cons": cons["relaxation_volumetric_strain"][-1] if cons.height else 0.0,
        "relax_ev_end": m["relaxation_volumetric_strain"][-1],
    }
    if shear.height == 0:
        r["gamma_end"] = 0.0
        return r
    g = shear["shear_strain"].to_list()
    ev = shear["volumetric_strain"].to_list()
    br = shear["relative_breakage"].to_list()
    r["curves"] = {
        "gamma": g,
        "stress_ratio": shear["stress_ratio"].to_list(),
        "volumetric_strain": ev,
        "relative_breakage": br,
        "particle_count": [float(x) for x in shear["particle_count"].to_list()],
        "void_ratio": shear["void_ratio"].to_list(),
    }
    r["gamma_end"] = g[-1]
    r["br_start"], r["br_end"] = br[0], br[-1]
    r["ev_end"] = ev[-1]
    k = max(range(len(ev)), key=lambda i: ev[i])
    r["ev_max"], r["gamma_dil"] = ev[k], g[k]
    gained = br[-1] - br[0]
    r["br_share_before_dil"] = (br[k] - br[0]) / gained if gained > 0 else None
    late = shear.filter((pl.col("shear_strain") >= LATE[0]) & (pl.col("shear_strain") <= LATE[1]))
    r["e_late"] = late["void_ratio"].mean() if late.height else None
    window = shear.filter(pl.col("shear_strain") >= 0.10)
    r["ratio_peak"] = shear["stress_ratio"].max()
    r["ratio_mean"] = window["stress_ratio"].mean() if window.height else None
    # Fluctuation: the standard deviation of τ/σ_y about its 0.02-wide running mean, γ ≥ 0.10.
    if window.height > 10:
        gw, rw = window["shear_strain"].to_list(), window["stress_ratio"].to_list()
        dev, lo, hi, acc = [], 0, 0, 0.0
        for gi, ri in zip(gw, rw):
            # The window [gi − 0.01, gi + 0.01], slid along the sorted samples.
            while hi < len(gw) and gw[hi] <= gi + 0.01:
                acc += rw[hi]
                hi += 1
            while gw[lo] < gi - 0.01:
                acc -= rw[lo]
                lo += 1
            dev.append(ri - acc / (hi - lo))
        r["ratio_fluct"] = math.sqrt(sum(d * d for d in dev) / len(dev))
    else:
        r["ratio_fluct"] = None
    r["max_inertial"] = shear["inertial_number"].max()
    r["sigma_mean_pa"] = shear["vertical_stress_pa"].mean()
    ev_table = table(run, "breakage_events")
    shear_start_t = shear["sim_time_s"][0]
    if ev_table is not None and ev_table.height:
        r["events_cons"] = ev_table.filter(pl.col("sim_time_s") < shear_start_t).height
        r["events_shear"] = ev_table.height - r["events_cons"]
        # Per event, the shear strain at its time (events while consolidating at γ = 0).
        times = shear["sim_time_s"].to_list()
        r["event_gamma"] = [
            (interp(times, g, t) if t >= shear_start_t else 0.0) or g[-1] for t in ev_table["sim_time_s"].to_list()
        ]
        r["events_before_dil"] = sum(1 for x in r["event_gamma"][r["events_cons"] :] if x <= r["gamma_dil"])
    else:
        r["events_cons"] = r["events_shear"] = r["events_before_dil"] = 0
        r["event_gamma"] = []
    near, inside, locs = event_locations(run, r["d50_start_m"])
    r["near"], r["inside"], r["locations"] = near, inside, locs
    cf = table(run, "contact_forces")
    if cf is not None:
        cf = cf.filter(pl.col("shear_strain").is_not_null()).sort("step")
        r["force_curves"] = {
            "gamma": cf["shear_strain"].to_list(),
            "candidates": cf["mean_normal_force_candidates_n"].to_list(),
            "all": cf["mean_normal_force_n"].to_list(),
        }
        fc = r["force_curves"]
        if len(fc["gamma"]) > 2:
            f0 = fc["candidates"][0]
            fd = interp(fc["gamma"], fc["candidates"], r["gamma_dil"]) or f0
            fe = fc["candidates"][-1]
            r["force_rise"] = fd / f0 - 1.0 if f0 else None
            r["force_fall"] = fe / fd - 1.0 if fd else None
            r["force_peak_gamma"] = fc["gamma"][max(range(len(fc["gamma"])), key=lambda i: fc["candidates"][i])]
    return r


# ---- statistics -------------------------------------------------------------------------------


def mean_sd(xs):
    xs = [x for x in xs if x is not None and not (isinstance(x, float) and math.isnan(x))]
    if not xs:
        return None, None, 0
    m = sum(xs) / len(xs)
    sd = math.sqrt(sum((x - m) ** 2 for x in xs) / (len(xs) - 1)) if len(xs) > 1 else 0.0
    return m, sd, len(xs)


def fmt(xs, digits=3, scale=1.0, pct=False):
    m, sd, n = mean_sd([None if x is None else x * scale for x in xs])
    if m is None:
        return "–"
    if pct:
        return f"{100 * m:.{digits}f} ± {100 * sd:.{digits}f} %"
    return f"{m:.{digits}f} ± {sd:.{digits}f}"


def band(runs, key, source="curves"):
    """Mean and standard deviation over runs of a curve on the γ grid (where ≥ 2 runs reach it)."""
    xs, mean, lo, hi = [], [], [], []
    for gam in GAMMA_GRID:
        vals = []
        for r in runs:
            c = r.get(source)
            if not c:
                continue
            v = interp(c["gamma"], c[key], gam)
            if v is not None and not math.isnan(v):
                vals.append(v)
        if len(vals) >= min(2, len(runs)):
            m, sd, _ = mean_sd(vals)
            xs.append(gam)
            mean.append(m)
            lo.append(m - sd)
            hi.append(m + sd)
    return xs, mean, lo, hi


def diff_vs_scatter(a, b):
    """Mean difference a − b and its standard error from the two ensembles' scatter."""
    ma, sa, na = mean_sd(a)
    mb, sb, nb = mean_sd(b)
    if ma is None or mb is None or na < 1 or nb < 1:
        return None, None
    se = math.sqrt((sa**2 / na if na > 1 else 0) + (sb**2 / nb if nb > 1 else 0))
    return ma - mb, se


def judged(d, se, unit=1.0, digits=4):
    if d is None:
        return "–"
    text = f"{d * unit:+.{digits}f} (± {se * unit:.{digits}f} s.e.)"
    if se == 0:
        return text
    return text + (" — beyond 2 s.e." if abs(d) > 2 * se else " — within the seed scatter")


def share_verdict(cr):
    """Whether most of the shear's crushing came before the dilation point, per stress."""
    parts = []
    for s in ["200", "400"]:
        m, _, _ = mean_sd([r.get("br_share_before_dil") for r in cr[s]])
        g, _, _ = mean_sd([r.get("gamma_dil") for r in cr[s]])
        if m is None:
            parts.append(f"{s} kPa: –")
        else:
            parts.append(f"{s} kPa: {'yes' if m > 0.5 else 'no'} (dilation from γ ≈ {g:.3f})")
    return "; ".join(parts)


# ---- figures ----------------------------------------------------------------------------------


def figure(path, title, ylabel, series, hline=None):
    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=110)
    for label, colour, (xs, mean, lo, hi) in series:
        if not xs:
            continue
        ax.plot(xs, mean, color=colour, label=label, lw=1.6)
        ax.fill_between(xs, lo, hi, color=colour, alpha=0.2, lw=0)
    for y, label, colour in hline or []:
        ax.axhline(y, color=colour, ls="--", lw=1, label=label)
    ax.set_xlabel("shear strain γ")
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def location_figure(path, by_case, width_m):
    fig, axes = plt.subplots(1, 2, figsize=(8.0, 4.0), dpi=110, sharey=True)
    for ax, case in zip(axes, ["200kpa_crushable", "400kpa_crushable"]):
        for r in by_case[case]:
            for left, y, near, _ in r.get("locations", []):
                ax.plot(left, y, "o", ms=3, color="tab:red" if near else "tab:blue", alpha=0.7)
        ax.set_xlim(0, width_m)
        ax.set_title(f"{LABEL[case]}: breakages (all seeds)", fontsize=9)
        ax.set_xlabel("x from the left inner face at the event (m)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("y above the floor (m)")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


# ---- the report -------------------------------------------------------------------------------


def machine():
    model, avx512 = platform.processor() or "?", False
    try:
        text = Path("/proc/cpuinfo").read_text()
        for line in text.splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
            if line.startswith("flags"):
                avx512 = "avx512f" in line.split()
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} cores, {'with' if avx512 else 'without'} AVX-512 (so the {'AVX-512' if avx512 else 'portable'} force path)"


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("study", type=Path)
    ap.add_argument("--seeds", nargs="+", type=int, required=True)
    ap.add_argument("--experiments", nargs="*", default=[])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--figures", type=Path, required=True)
    a = ap.parse_args()

    by_case = {c: [] for c in CASES}
    for s in a.seeds:
        for c in CASES:
            r = read_run(a.study / f"seed{s}" / f"shear_{c}")
            if r is None:
                raise SystemExit(f"{a.study}/seed{s}/shear_{c}: no analysis tables (run `analyze` on it first)")
            r["seed"] = s
            by_case[c].append(r)
    experiments = {}
    for name in a.experiments:
        r = read_run(a.study / "experiments" / name)
        if r is not None:
            status = (a.study / "experiments" / name / "exit_status")
            r["exit"] = int(status.read_text().strip()) if status.exists() else None
            experiments[name] = r

    a.figures.mkdir(parents=True, exist_ok=True)
    for old in a.figures.glob("*"):
        if old.is_file():
            old.unlink()
    fig_rel = os.path.relpath(a.figures, a.out.parent)

    # The critical state of the grading: the uncrushable runs' late void ratio, per stress.
    e_cs = {}
    for s in ["200", "400"]:
        e_cs[s] = mean_sd([r.get("e_late") for r in by_case[f"{s}kpa_uncrushable"]])
    for c in CASES:
        ecs = e_cs[c[:3]][0]
        for r in by_case[c]:
            r["psi"] = r["e_cons"] - ecs if (r["e_cons"] is not None and ecs is not None) else None

    L = []
    w = L.append
    n_seeds = len(a.seeds)
    gamma_target = max(r["gamma_end"] for rs in by_case.values() for r in rs)
    w("# The study's simple-shear runs: an ensemble against Liu, Wang & Shen (2017)")
    w("")
    w("Generated by `snakemake -s pipelines/Snakefile -c2 results --forcerun results` (which runs")
    w("`scripts/study_report.py` on the ensemble's logs); every number and figure below is printed by")
    w("that command at the revision the logs name. Do not edit by hand.")
    w("")
    revs = sorted({table(r["run"], "run")["git_revision"][0] for rs in list(by_case.values()) + [list(experiments.values())] for r in rs})
    w(f"- **Ensemble**: {n_seeds} specimen seeds ({', '.join(map(str, a.seeds))}) × the four cases "
      f"(`examples/shear_{{200,400}}kpa_{{crushable,uncrushable}}.toml` on `examples/specimen.toml`), "
      f"sheared to γ = {gamma_target:.3f}. Engine revision(s) the logs name: {', '.join(revs)} "
      "(`-dirty`: built with uncommitted changes).")
    w("- **Curves** are the mean over seeds with a band of ± one standard deviation; numbers are "
      "mean ± standard deviation over seeds. A difference between cases counts as a trend only "
      "when it exceeds twice its standard error (s.e., from the two ensembles' scatter).")
    walls_s = [r["wall_s"] for rs in by_case.values() for r in rs if r["wall_s"]]
    w(f"- **Cost**: the {len(walls_s)} shear runs took {sum(walls_s):.0f} s of simulation in all "
      f"({min(walls_s):.0f}–{max(walls_s):.0f} s each, one thread each, two at a time: ≈ "
      f"{sum(walls_s) / 2 / 60:.1f} min on 2 cores), on {machine()}.")
    unfinished = [f"{r['run']} ({r['status']}: {r['message']})" for rs in by_case.values() for r in rs if r["status"] != "completed"]
    w("- **Runs that did not finish**: " + ("; ".join(unfinished) if unfinished else "none; every ensemble run reached its target strain."))
    w("")

    # ---- the fidelity table
    w("## Fidelity: the study against crushdem")
    w("")
    w("Nothing below was calibrated: the study's stated parameters (k_n, k_s, η, μ, ρ, σ_max,1mm, k, the")
    w("A_f threshold, d_min_break = 2.5 mm) are used as given. The unknowns of the study — the stand-in")
    w("grading, the preparation (drawn unjammed at e₀ = 0.20 and consolidated at μ = 1.0, so that the")
    w("sheared specimen starts looser than critical), the fragments' insertion (inscribed, growing at")
    w("fixed mass) and the overlap guard —")
    w("were chosen on the specimen's state and the fragments' sanity, never on the particle counts or")
    w("B_r. The study's particle counts and B_r are therefore validation targets, not fits.")
    w("")
    w("| quantity | study | crushdem, 200 kPa | crushdem, 400 kPa | agreement |")
    w("|---|---|---|---|---|")
    cr = {s: by_case[f"{s}kpa_crushable"] for s in ["200", "400"]}
    un = {s: by_case[f"{s}kpa_uncrushable"] for s in ["200", "400"]}

    def counts(rs):
        return f"{fmt([r['n0'] for r in rs], 0)} → {fmt([r['n_cons'] for r in rs], 0)} → {fmt([r['n_end'] for r in rs], 0)}"

    w(f"| particles, crushable (start → consolidated → γ = {gamma_target:.2f}) | {STUDY['particles_start']} → "
      f"{STUDY['particles_end']['200']} (200 kPa), → {STUDY['particles_end']['400']} (400 kPa) | "
      f"{counts(cr['200'])} | {counts(cr['400'])} | " +
      ", ".join(f"{s} kPa: {mean_sd([r['n_end'] - r['n0'] for r in cr[s]])[0]:.0f} added of the study's "
                f"{STUDY['particles_end'][s] - STUDY['particles_start']}" for s in ["200", "400"]) + " |")
    w(f"| particles added while consolidating / while shearing | – | "
      f"{fmt([r['n_cons'] - r['n0'] for r in cr['200']], 0)} / {fmt([r['n_end'] - r['n_cons'] for r in cr['200']], 0)} | "
      f"{fmt([r['n_cons'] - r['n0'] for r in cr['400']], 0)} / {fmt([r['n_end'] - r['n_cons'] for r in cr['400']], 0)} | – |")
    w(f"| B_r at γ = {gamma_target:.2f} (the study's at 0.35) | {100 * STUDY['breakage_end']['200']:.2f} % / {100 * STUDY['breakage_end']['400']:.2f} % | "
      f"{fmt([r.get('br_end') for r in cr['200']], 2, pct=True)} | {fmt([r.get('br_end') for r in cr['400']], 2, pct=True)} | "
      + ", ".join(f"{s} kPa: {mean_sd([r.get('br_end') for r in cr[s]])[0] / STUDY['breakage_end'][s]:.2f} × the study's" for s in ["200", "400"]) + " |")
    w(f"| more breakage at 400 than at 200 kPa | yes | – | – | B_r(400) − B_r(200) = "
      f"{judged(*diff_vs_scatter([r.get('br_end') for r in cr['400']], [r.get('br_end') for r in cr['200']]), 100, 2)} (%) |")
    w(f"| share of the shear's B_r gained before the dilation point (largest ε_v) | most of it | "
      f"{fmt([r.get('br_share_before_dil') for r in cr['200']], 2)} | {fmt([r.get('br_share_before_dil') for r in cr['400']], 2)} | "
      + share_verdict(cr) + " |")
    w(f"| largest contraction ε_v, crushable − uncrushable | > 0 (crushable contracts more) | "
      f"{judged(*diff_vs_scatter([r.get('ev_max') for r in cr['200']], [r.get('ev_max') for r in un['200']]))} | "
      f"{judged(*diff_vs_scatter([r.get('ev_max') for r in cr['400']], [r.get('ev_max') for r in un['400']]))} | – |")
    w(f"| ε_v at γ = {gamma_target:.2f}, crushable − uncrushable | > 0 | "
      f"{judged(*diff_vs_scatter([r.get('ev_end') for r in cr['200']], [r.get('ev_end') for r in un['200']]))} | "
      f"{judged(*diff_vs_scatter([r.get('ev_end') for r in cr['400']], [r.get('ev_end') for r in un['400']]))} | – |")
    w(f"| τ/σ_y fluctuation (s.d. about a running mean, γ ≥ 0.10), crushable − uncrushable | not quantified | "
      f"{judged(*diff_vs_scatter([r.get('ratio_fluct') for r in cr['200']], [r.get('ratio_fluct') for r in un['200']]))} | "
      f"{judged(*diff_vs_scatter([r.get('ratio_fluct') for r in cr['400']], [r.get('ratio_fluct') for r in un['400']]))} | – |")
    w(f"| candidates' mean normal force (A_f > 0.33, Fig. 13): change from the start of shear to the dilation point / from there to the end | rises, then falls | "
      f"{fmt([r.get('force_rise') for r in cr['200']], 1, pct=True)} / {fmt([r.get('force_fall') for r in cr['200']], 1, pct=True)} | "
      f"{fmt([r.get('force_rise') for r in cr['400']], 1, pct=True)} / {fmt([r.get('force_fall') for r in cr['400']], 1, pct=True)} | – |")
    near = {s: (sum(r["near"] for r in cr[s]), sum(r["inside"] for r in cr[s])) for s in ["200", "400"]}
    x0, _, x1, _ = box_of_specimen()
    d50 = mean_sd([r["d50_start_m"] for r in cr["200"]])[0]
    band_share = min(1.0, 2 * NEAR_D50 * d50 / (x1 - x0))
    w(f"| breakages within {NEAR_D50:g} d50 of the side walls / inside (all seeds, consolidation included) | 200 kPa: mainly at the boundaries | "
      f"{near['200'][0]} / {near['200'][1]} | {near['400'][0]} / {near['400'][1]} | the band is {100 * band_share:.0f} % of the width |")
    w("")

    # ---- the specimen's state
    w("## The specimen's state")
    w("")
    w(f"The critical void ratio of this grading, e_cs, is the uncrushable runs' mean void ratio over "
      f"γ ∈ [{LATE[0]}, {LATE[1]}] (e of the whole specimen, base and top rings included); ψ = e − e_cs "
      f"at the start of shear, against the uncrushable e_cs at the same σ_y.")
    w("")
    w("| case | e after consolidation | e over γ ∈ [0.25, 0.35] | ψ at the start of shear | σ_y at the end of consolidation (kPa) |")
    w("|---|---|---|---|---|")
    for c in CASES:
        rs = by_case[c]
        w(f"| {LABEL[c]} | {fmt([r['e_cons'] for r in rs], 4)} | {fmt([r.get('e_late') for r in rs], 4)} | "
          f"{fmt([r.get('psi') for r in rs], 4)} | {fmt([r['sigma_cons_pa'] for r in rs], 1, 1e-3)} |")
    w("")
    w("Per seed, ψ at the start of shear: " + "; ".join(
        f"{LABEL[c]} " + ", ".join(f"{r['psi']:+.4f}" for r in by_case[c] if r.get("psi") is not None) for c in CASES) + ".")
    w("")

    # ---- the curves
    w("## The curves")
    w("")
    w("| case | peak τ/σ_y | mean τ/σ_y, γ ≥ 0.10 | largest ε_v (at γ) | ε_v at the end | B_r at the end | breakages consolidating / shearing (before the dilation point) | relaxations' ε_v, consolidating / shearing | max I | mean σ_y (kPa) |")
    w("|---|---|---|---|---|---|---|---|---|---|")
    for c in CASES:
        rs = by_case[c]
        w(f"| {LABEL[c]} | {fmt([r.get('ratio_peak') for r in rs])} | {fmt([r.get('ratio_mean') for r in rs])} | "
          f"{fmt([r.get('ev_max') for r in rs], 4)} ({fmt([r.get('gamma_dil') for r in rs], 3)}) | {fmt([r.get('ev_end') for r in rs], 4)} | "
          f"{fmt([r.get('br_end') for r in rs], 2, pct=True)} | {fmt([r.get('events_cons') for r in rs], 1)} / "
          f"{fmt([r.get('events_shear') for r in rs], 1)} ({fmt([r.get('events_before_dil') for r in rs], 1)}) | "
          f"{fmt([r['relax_ev_cons'] for r in rs], 4)} / {fmt([r['relax_ev_end'] - r['relax_ev_cons'] for r in rs], 4)} | "
          f"{max(r.get('max_inertial') or 0 for r in rs):.2e} | {fmt([r.get('sigma_mean_pa') for r in rs], 1, 1e-3)} |")
    w("")
    w("ε_v is contraction positive, from the start of shear; the relaxations' ε_v is the cap's movement "
      "during the relaxations after breakages (−Δy/H), the part of the volume change the insertions "
      "themselves cause (`relaxation_volumetric_strain` in the macro series).")
    w("")
    charts = [
        ("stress_ratio", "Stress ratio (top ring)", "τ / σ_y", CASES, None),
        ("volumetric_strain", "Volumetric strain (contraction positive)", "ε_v", CASES, None),
        ("relative_breakage", "Hardin's relative breakage", "B_r", ["200kpa_crushable", "400kpa_crushable"], None),
        ("particle_count", "Particles", "count", ["200kpa_crushable", "400kpa_crushable"], None),
        ("void_ratio", "Void ratio (dashed: e_cs of each stress)", "e", CASES,
         [(e_cs[s][0], f"e_cs, {s} kPa", COLOUR[f"{s}kpa_uncrushable"]) for s in ["200", "400"] if e_cs[s][0]]),
    ]
    for stem, title, ylabel, cases, hl in charts:
        figure(a.figures / f"{stem}.png", f"{title}: mean ± s.d. of {n_seeds} seeds", ylabel,
               [(LABEL[c], COLOUR[c], band(by_case[c], stem)) for c in cases], hl)
        w(f"![{title}]({fig_rel}/{stem}.png)")
    figure(a.figures / "normal_force.png", "Mean normal force of the breakage candidates (A_f > 0.33), Fig. 13", "N (per metre)",
           [(LABEL[c] + ", candidates", COLOUR[c], band(by_case[c], "candidates", "force_curves")) for c in CASES])
    w(f"![candidates' mean normal force]({fig_rel}/normal_force.png)")
    w("")

    # ---- where the grains break
    w("## Where the grains break: the ring ends")
    w("")
    w(f"A breakage is at the boundary when the parent's centre lies within {NEAR_D50:g} d50 "
      f"({1e3 * NEAR_D50 * d50:.0f} mm) of the left or right inner face at its height, at the step of "
      f"the event (the faces follow their rings). The two bands hold {100 * band_share:.0f} % of the width, "
      "so a uniform spread would put that share of the events there.")
    w("")
    w("| case | at the boundary | inside | share at the boundary |")
    w("|---|---|---|---|")
    for s in ["200", "400"]:
        nb, ni = near[s]
        w(f"| {s} kPa crushable | {nb} | {ni} | {100 * nb / max(1, nb + ni):.0f} % |")
    w("")
    location_figure(a.figures / "breakage_locations.png", by_case, x1 - x0)
    w(f"![breakage locations]({fig_rel}/breakage_locations.png)")
    w("")

    # ---- what is known about the disagreements
    w("## What limits the agreement")
    w("")
    w("- **One breaking force for every size.** With the study's 1/r strength law (k = 1) every disc "
      "breaks when its largest contact force reaches π t σ_max,1mm · 1 mm = 15.7 kN, whatever its "
      "size; only the discs on the strongest chains get there, and at 200 kPa few do. The A_f > 0.33 "
      "filter selects most loaded discs (few contacts make A_f large), so the strength decides.")
    w("- **Small fragments at a constant k_n.** A contact carrying F overlaps F / k_n whatever the "
      "sizes, so a 0.46 mm fragment (the smallest from a 2.5 mm parent) under the breaking force "
      "overlaps about two of its radii; the guard allows 2.0 in the crushable scenes, and the "
      "largest overlap each run reached is in the experiments table. The smallest fragments set Δt.")
    w("- **The grading and the preparation are stand-ins**: the study gives neither its exact grading "
      "nor how its specimen reached e₀ = 0.15; the state that matters, ψ, is measured above.")
    w("")

    # ---- experiments
    if experiments:
        cfg = experiment_config()
        w(f"## One change at a time (seed {a.seeds[0]})")
        w("")
        w("Each experiment changes one thing against the ensemble's run of the same case on the first "
          "seed (listed first); the changes are `pipelines/config.yaml`'s `study_experiments`. One seed "
          "each: read a difference against the ensemble's seed scatter above.")
        w("")
        w("| run | change | ended | particles | B_r at the end | largest ε_v (at γ) | relaxations' ε_v, shearing | breakages at the boundary / inside | largest overlap / r (shearing) | smallest Δt (s) | steps | wall (s) |")
        w("|---|---|---|---|---|---|---|---|---|---|---|---|")

        def row(name, change, r):
            if r["status"] == "completed":
                ended = "γ = %.3f" % r["gamma_end"]
            else:
                ended = f"stopped at γ = {r['gamma_end']:.3f}: {r['message'][:200]}".replace("|", "/")
            w(f"| {name} | {change} | {ended} | {r['n0']} → {r['n_end']} | "
              f"{100 * (r.get('br_end') or 0):.2f} % | {r.get('ev_max', 0):.4f} ({r.get('gamma_dil', 0):.3f}) | {r['relax_ev_end'] - r['relax_ev_cons']:.4f} | "
              f"{r.get('near', 0)} / {r.get('inside', 0)} | {r['max_overlap_shear'] or 0:.3f} | {r['dt_min_s']:.2e} | {r['steps']} | {r['wall_s']:.0f} |")

        for case in CASES:
            names = [n for n in experiments if cfg.get(n, {}).get("case") == case]
            if not names:
                continue
            base = next(r for r in by_case[case] if r["seed"] == a.seeds[0])
            row(f"{LABEL[case]} (seed {a.seeds[0]})", "— (the scene as committed)", base)
            for name in names:
                row(name, ", ".join(f"`{kv}`" for kv in cfg[name]["set"]), experiments[name])
        w("")
    a.out.write_text("\n".join(L) + "\n")
    print(f"wrote {a.out} and {len(list(a.figures.glob('*.png')))} figures in {a.figures}")


def experiment_config():
    """The experiments' case and KEY=VALUE list, from pipelines/config.yaml (read with the yaml
    module Snakemake installs)."""
    import yaml

    cfg = yaml.safe_load((ROOT / "pipelines/config.yaml").read_text())
    return cfg.get("study_experiments", {})


if __name__ == "__main__":
    main()
