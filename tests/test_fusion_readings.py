"""The fusion's readings: the peak-scaled BPA, γ, ageing, the registered grid and the selection rule."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from memory import (
    BPA_MODES,
    PPUM,
    FreMEn,
    Grid,
    MultiTargetTracker,
    OfflineMemory,
    OfflineOnly,
    StaticCounts,
    WorkingMemory,
    combine,
    peak_bpa,
    source_weight,
)
from rho_bench.experiments.config import load_experiment
from rho_bench.memory_lineup import (
    CHOSEN_READING,
    GAMMA_SIGMA,
    GAMMA_UNIT,
    MEMORIES,
    PPUM_READINGS,
    PRINTED_READING,
    SHARED_READING,
    PPUMReading,
    build_memories,
)
from rho_bench.report.fusion import CASE1_SCENARIOS, SELECTION_SCENARIOS, select_reading

GRID = Grid((0.0, 0.0), 1.0, (8, 8))


def flat_olm(level: float = 0.2) -> OfflineMemory:
    return OfflineMemory(GRID, StaticCounts(np.full(GRID.shape, level)))


def wm() -> WorkingMemory:
    return WorkingMemory(GRID, MultiTargetTracker(birth_hits=1))


def test_peak_bpa_values_and_bad_input():
    c = np.array([[0.0, 1.0], [2.0, 4.0]])
    np.testing.assert_allclose(peak_bpa(c), c / 4.0)
    np.testing.assert_allclose(peak_bpa(c, peak=2.0), np.minimum(c / 2.0, 1.0))
    np.testing.assert_array_equal(peak_bpa(np.zeros((2, 2))), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="peak"):
        peak_bpa(c, peak=0.0)
    with pytest.raises(ValueError, match="counts"):
        peak_bpa([[-1.0, 1.0]])
    assert "peak" in BPA_MODES


def test_bad_mode_and_gamma_are_named():
    with pytest.raises(ValueError, match="mode"):
        PPUM(flat_olm(), mode="peaked")
    with pytest.raises(ValueError, match="gamma"):
        PPUM(flat_olm(), gamma=0.0)
    with pytest.raises(ValueError, match="balance_rule"):
        PPUM(flat_olm(), balance_rule="average")


def test_peak_mode_fuses_masses_of_order_one():
    olm = flat_olm(0.2)
    ppum = PPUM(olm, mode="peak", working_memory=wm())
    assert ppum.name == "ppum-peak"
    fov = GRID.disc_mask([4.0, 4.0], 2.0)
    ppum.observe([[4.5, 4.5], [4.4, 4.6]], fov, 0.0)  # two people in cell (4, 4)
    est = ppum.estimate(0.0).values
    c_peak = max(0.2, ppum.ev_counts.max())
    m_s, m_f = ppum.ev_counts / c_peak, np.full(GRID.shape, 0.2 / c_peak)
    w = source_weight(ppum.wm.mean_variance, ppum.gamma)
    nz = ppum.ev_counts > 0
    np.testing.assert_allclose(est[nz], combine(m_s[nz], m_f[nz], w), rtol=1e-12)  # eq. 26 + 30 as they are
    np.testing.assert_allclose(est[~fov], m_f[~fov])
    cell = (4, 4)
    assert est[cell] == pytest.approx(combine(1.0, 0.2 / c_peak, w)) and est[cell] > 0.99
    # the OLM alone in peak mode: its busiest cell is 1; its distribution is the normalised counts
    olm_only = OfflineOnly(olm, mode="peak")
    assert olm_only.estimate(0.0).values.max() == 1.0
    np.testing.assert_allclose(olm_only.distribution(0.0).values, np.full(GRID.shape, 1 / 64))
    d = ppum.distribution(0.0).values
    assert d.sum() == pytest.approx(1.0) and d[cell] == d.max()


def test_larger_gamma_moves_the_fused_map_towards_the_olm():
    # Σ ≈ 0.01 m²: γ = −1 gives w_s ≈ 0.995, γ = −100 gives w_s ≈ 0.68; with the mean reading the
    # balanced OLM mass then stays nearer the OLM, so where the sensor sees more people than the OLM
    # expects the fused mass is lower, and the map is closer to the OLM's.
    counts = np.full(GRID.shape, 0.2)
    counts[0, 0] = 3.0  # the peak is elsewhere, so the seen cells hold masses below 1
    olm = OfflineMemory(GRID, StaticCounts(counts))
    mems = {
        g: PPUM(olm, gamma=g, mode="peak", balance_rule="mean", working_memory=wm()) for g in (-1.0, -100.0)
    }
    fov = GRID.disc_mask([4.0, 4.0], 2.5)
    for m in mems.values():
        m.observe([[4.5, 4.5], [3.5, 3.5]], fov, 0.0)
    assert mems[-100.0].ev_w[fov].max() < 0.8 < mems[-1.0].ev_w[fov].min()
    e1, e100 = mems[-1.0].estimate(0.0).values, mems[-100.0].estimate(0.0).values
    base = counts / 3.0  # the OLM's peak-mode masses
    busy = mems[-1.0].ev_counts > 0.5
    assert (e100[busy] < e1[busy]).all()
    assert np.abs(e100 - base).sum() < np.abs(e1 - base).sum()


def test_ageing_relaxes_the_peak_reading_to_the_olm():
    olm = flat_olm(0.2)
    fresh = PPUMReading("peak", "paper", GAMMA_UNIT, False).build(olm, wm)
    aged = PPUMReading("peak", "paper", GAMMA_UNIT, True).build(olm, wm)
    fov = GRID.disc_mask([4.0, 4.0], 2.0)
    for m in (fresh, aged):
        m.observe([[4.5, 4.5]], fov, 0.0)
    truth_olm = OfflineOnly(olm).distribution(500.0).values
    err = {k: np.abs(m.distribution(500.0).values - truth_olm).sum() for k, m in (("f", fresh), ("a", aged))}
    assert err["a"] < 1e-6 < err["f"]


def test_grid_is_registered_and_listed():
    names = [r.name for r in PPUM_READINGS]
    assert len(names) == len(set(names)) == 32
    assert names[0] == PRINTED_READING.name == "ppum-norm-eq26-g1-fresh"
    assert SHARED_READING.name == "ppum-shared-eq26-g1-fresh" and SHARED_READING in PPUM_READINGS
    assert {r.bpa for r in PPUM_READINGS} == {"normalized", "shared", "occupancy", "peak"}
    assert {r.gamma for r in PPUM_READINGS} == {GAMMA_UNIT, GAMMA_SIGMA}
    for n in names + ["ppum-chosen", "ppum-shared"]:
        assert n in MEMORIES
    # γ is ours in every description, never the paper's
    for r in PPUM_READINGS:
        d = MEMORIES.get(r.name).description
        assert ("ours, unit rule" in d) != ("ours, median-Sigma rule" in d), d
    assert "gamma ours" in MEMORIES.get(PRINTED_READING.name).description
    assert "ours" in MEMORIES.get("ppum").description and "ours" in MEMORIES.get("ppum-shared").description
    assert CHOSEN_READING in PPUM_READINGS
    out = subprocess.run(
        [sys.executable, "-m", "rho_bench.cli", "list", "--json"], capture_output=True, text=True, check=True
    )
    listed = json.loads(out.stdout)["memories"]
    assert set(names) <= set(listed) and "ppum-chosen" in listed


def test_printed_reading_is_memory_ppum_and_the_shared_one_ppum_shared():
    rng = np.random.default_rng(3)
    frames = rng.poisson(0.3, (20, *GRID.shape)).astype(float)
    olm = OfflineMemory(GRID, FreMEn(order=0).fit(np.arange(20.0), frames))
    names = ["ppum", PRINTED_READING.name, "ppum-shared", SHARED_READING.name]
    mems = build_memories(olm, names, person_sigma=0.5)
    assert mems["ppum"].normaliser == "own" and mems[SHARED_READING.name].normaliser == "shared"
    fov = GRID.disc_mask([4.0, 4.0], 3.0)
    for t in range(4):
        for m in mems.values():
            m.observe([[4.2, 4.1], [5.5, 3.3]], fov, float(t))
    a, b, c, d = (m.distribution(5.0).values for m in mems.values())
    np.testing.assert_allclose(a, b, rtol=0, atol=0)
    np.testing.assert_allclose(c, d, rtol=0, atol=0)
    assert np.abs(a - c).max() > 1e-3  # two readings, two maps


def _rows(scores: dict[str, float], seeds=(0, 1)) -> pd.DataFrame:
    rows = []
    for scen in ("case1-anomaly1", "case1-anomaly2", "case1-anomaly1-paper", "case1-anomaly2-paper"):
        for s in seeds:
            r = {
                "experiment": "case1-fusion-dev",
                "task": "memory-eval",
                "scenario": scen,
                "seed": s,
                "status": "ok",
            }
            r.update({f"rmse_{k}": v + 1e-6 * s for k, v in scores.items()})
            rows.append(r)
    return pd.DataFrame(rows)


def test_selection_rule_lowest_then_closest_to_printed():
    # three factors changed, lowest score, but within 1 % of a reading that changes only one: that wins
    far = PPUMReading("peak", "mean", GAMMA_SIGMA, False)
    near = PPUMReading("normalized", "paper", GAMMA_UNIT, True)
    other = PPUMReading("occupancy", "paper", GAMMA_UNIT, False)
    df = _rows({far.name: 0.0100, near.name: 0.01005, other.name: 0.0090})
    chosen, scores = select_reading(df, readings=(far, near, other))
    assert chosen == other  # 10 % lower: not a tie, lowest wins
    df = _rows({far.name: 0.0100, near.name: 0.01005, other.name: 0.0200})
    chosen, _ = select_reading(df, readings=(far, near, other))
    assert chosen == near
    chosen, _ = select_reading(df, readings=(far, near, other), tolerance=0.0)
    assert chosen == far
    with pytest.raises(ValueError, match="tolerance"):
        select_reading(df, tolerance=-0.1)
    with pytest.raises(ValueError, match="rows"):
        select_reading(df.drop(columns=[c for c in df if c.startswith("rmse_")]), readings=(far,))


def test_fusion_experiments_expand_to_their_seeds():
    ev = load_experiment("case1-fusion").expand()
    dev = load_experiment("case1-fusion-dev").expand()
    assert sorted({s.seed for s in ev}) == list(range(10, 30)) and len(ev) == 120
    assert sorted({s.seed for s in dev}) == list(range(10)) and len(dev) == 40
    assert {s.scenario for s in ev} == set(CASE1_SCENARIOS.values())
    assert {s.scenario for s in dev} == set(SELECTION_SCENARIOS)  # the rule's four cells
    for spec in (ev[0], dev[0]):
        assert set(dict(spec.options)["memories"].split(",")[2:]) == {r.name for r in PPUM_READINGS}
    mems = dict(ev[0].options)["memories"].split(",")
    assert mems[:2] == ["olm", "pum"] and set(mems[2:]) == {r.name for r in PPUM_READINGS}


def test_table_i_renders_both_protocols_paired_differences_and_the_ordering():
    from rho_bench.report.fusion import table_i_fusion
    from rho_bench.report.stats import mean_ci

    rng = np.random.default_rng(0)
    rows = []
    for exp in ("case1-fusion", "case1-fusion-dev"):
        for scen in ("case1-anomaly1", "case1-anomaly2", "case1-anomaly1-paper", "case1-anomaly2-paper"):
            for seed in range(10, 16):
                base = 0.010 + 0.001 * rng.standard_normal()
                paper = scen.endswith("-paper")
                rows.append(
                    {
                        "experiment": exp,
                        "task": "memory-eval",
                        "scenario": scen,
                        "seed": seed,
                        "status": "ok",
                        "rmse_olm": base,
                        "rmse_pum": base - 0.001 - 1e-5 * seed,
                        f"rmse_{PRINTED_READING.name}": base - (0.002 if paper else -0.001) - 2e-5 * seed,
                    }
                )
    df = pd.DataFrame(rows)
    out = table_i_fusion(df)
    # the dev experiment is not shown
    assert [t.split(",")[1].strip() for t, _, _ in out] == ["case1-fusion"] * 2
    (t_robot, f_robot, s_robot), (t_paper, f_paper, s_paper) = out
    assert "protocol robot" in t_robot and "seeds 10–15" in t_robot and "protocol paper" in t_paper
    assert list(f_robot["memory"]) == ["olm", "pum", PRINTED_READING.name]
    assert f_robot.loc[2, "note"].startswith("paper's printed reading")
    g = df[(df.experiment == "case1-fusion") & (df.scenario == "case1-anomaly1")]
    m, h, n = mean_ci(g[f"rmse_{PRINTED_READING.name}"])
    assert f_robot.loc[2, "Anomaly 1: RMSE"] == f"{1e3 * m:.3f} ± {1e3 * h:.3f} (n=6)"
    dm, dh, _ = mean_ci(g[f"rmse_{PRINTED_READING.name}"] - g["rmse_olm"])
    assert f_robot.loc[2, "Anomaly 1: − OLM"] == f"{1e3 * dm:+.3f} ± {1e3 * dh:.3f}"
    assert f_robot.loc[0, "Anomaly 1: − OLM"] == "–" and f_robot.loc[2, "Anomaly 1: paper"] == "7.6"
    # robot: PPUM is 1e-3 worse than the OLM, so the ordering is reversed; paper: it holds
    assert "Anomaly 1 reversed, Anomaly 2 reversed" in s_robot
    assert "Anomaly 1 holds, Anomaly 2 holds" in s_paper


def test_selection_runs_over_both_normalisers_and_ignores_the_symmetric_cells():
    from rho_bench.report.fusion import reading_scores

    assert SHARED_READING.differs_from(PRINTED_READING) == 1  # the normaliser is one factor
    readings = (PRINTED_READING, SHARED_READING)
    df = _rows({PRINTED_READING.name: 0.0100, SHARED_READING.name: 0.00995})
    chosen, scores = select_reading(df, readings=readings)
    assert chosen == PRINTED_READING  # within 1 %: the printed one wins the tie
    assert scores[SHARED_READING.name] == pytest.approx(0.00995 + 0.5e-6)
    chosen, _ = select_reading(_rows({PRINTED_READING.name: 0.0100, SHARED_READING.name: 0.0090}), readings)
    assert chosen == SHARED_READING
    # rows of the symmetric protocol (whatever their values) leave the scores alone
    sym = df[df["scenario"].isin(["case1-anomaly1-paper", "case1-anomaly2-paper"])].copy()
    sym["scenario"] = sym["scenario"] + "-symmetric"
    sym[f"rmse_{SHARED_READING.name}"] = 1.0
    both = pd.concat([df, sym], ignore_index=True)
    pd.testing.assert_series_equal(reading_scores(both, readings), reading_scores(df, readings))


def test_table_i_shows_the_paper_feed_and_the_symmetric_variant_in_that_order():
    from rho_bench.report.fusion import table_i_fusion

    rows = []
    for scen in CASE1_SCENARIOS.values():
        for seed in range(10, 13):
            rows.append(
                {
                    "experiment": "case1-fusion",
                    "task": "memory-eval",
                    "scenario": scen,
                    "seed": seed,
                    "status": "ok",
                    "rmse_olm": 0.010 + 1e-4 * seed,
                    "rmse_pum": 0.009 + (1e-4 if scen.endswith("-symmetric") else 0.0),
                    f"rmse_{PRINTED_READING.name}": 0.008,
                    f"rmse_{SHARED_READING.name}": 0.0085,
                }
            )
    out = table_i_fusion(pd.DataFrame(rows))
    titles = [t for t, _, _ in out]
    protocols = [t.split("protocol ")[1].split(" ")[0].rstrip(":") for t in titles]
    assert protocols == ["robot", "paper", "paper-symmetric"]
    assert "PUM the exact anomalous positions, PPUM noisy ones" in titles[1]
    assert "ours: PUM and PPUM both fed the noisy" in titles[2]
    frame = out[2][1]
    note = dict(zip(frame["memory"], frame["note"], strict=True))
    assert note[PRINTED_READING.name].startswith("paper's printed")
    assert note[SHARED_READING.name].startswith("ours: shared normaliser")
    pum = frame.loc[frame["memory"] == "pum", "Anomaly 1: RMSE"].item()
    assert pum.startswith("9.100")  # the symmetric rows, not the paper feed's 9.000
