"""Recorded scenes as planning worlds: ``rho-bench plan --scenario recorded:<dataset>/<scene>``.

A generic ``t,id,x,y`` recording in a temporary data folder (``RHO_BENCH_DATA``) is listed and planned
end to end on the task road; the draw of start, goal and t0 keeps its rule (a recorded person's entry
and exit, at least L apart, covered by the recording, the person left out of the truth); bad input
(NaN positions, duplicate time stamps, too few trajectories, a scene smaller than the robot) ends the
command with exit 2 and one line naming the cause. With the shipped data (skipped with the fetch
command otherwise): the ATC hours are planned only where complete and their obstacles never sit
where people walked; the OLM sees only other data of the same place.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from rho_bench.cli import main
from rho_bench.evaluation import recorded_places as rp
from rho_bench.evaluation import recorded_worlds as rw
from rho_bench.experiments.scenarios import scenario_entry, scenario_kind
from rho_bench.worlds import disk_cache


def _write_csv(
    path: Path, seconds: float = 200.0, people: int = 50, seed: int = 0, walk: float = 11.0
) -> None:
    """People crossing a 12 m × 8 m plaza on two lanes at 0.8 m/s, sampled at 2 Hz, header ``t,id,x,y``."""
    rng = np.random.default_rng(seed)
    lines = ["t,id,x,y"]
    for pid in range(people):
        start = round(rng.uniform(0.0, seconds - walk / 0.8 - 2.0), 1)
        lane = pid % 2
        y = 2.0 + 4.0 * lane + rng.normal(0.0, 0.3)
        x0, vx = (0.5, 0.8) if lane == 0 else (0.5 + walk, -0.8)
        for k in range(int(walk / 0.8 / 0.5)):
            lines.append(f"{start + 0.5 * k:.2f},{pid},{x0 + vx * 0.5 * k:.3f},{y:.3f}")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


@pytest.fixture
def plaza(tmp_path, monkeypatch):
    """A data folder holding one generic recording ``my_site/plaza.csv``, an empty disk cache."""
    _write_csv(tmp_path / "data" / "my_site" / "plaza.csv")
    monkeypatch.setenv("RHO_BENCH_DATA", str(tmp_path / "data"))
    monkeypatch.setenv("RHO_BENCH_CACHE", str(tmp_path / "cache"))
    rp._place.cache_clear()
    yield tmp_path / "data"
    rp._place.cache_clear()


def test_generic_csv_is_listed_and_planned(plaza, capsys):
    assert scenario_kind("recorded:my_site/plaza") == "recorded"
    assert main(["list", "--json"]) == 0
    assert "recorded:my_site/plaza" in json.loads(capsys.readouterr().out)["scenarios"]
    argv = [
        "plan",
        "--scenario",
        "recorded:my_site/plaza",
        "--seed",
        "1",
        "--planner",
        "astar,cg1,rho",
        "--json",
    ]
    main(argv)
    rows = json.loads(capsys.readouterr().out)
    assert [r["planner"] for r in rows] == ["astar", "cg1", "rho"]
    place = rw.recorded_place("my_site", "plaza")
    xmin, xmax, ymin, ymax = place.bounds
    for r in rows:
        assert r["bounds"] == pytest.approx([xmin, xmax, ymin, ymax])
        assert r["obstacles"] == [] and r["walls"] == []
        assert r["recorded_covered"] is True and r["recorded_fit"].startswith("first 60%")
        assert r["recorded_t0_s"] >= place.window[0]
        path = np.asarray(r["path"], dtype=float)
        assert path[:, 0].min() >= xmin and path[:, 0].max() <= xmax
        assert path[:, 1].min() >= ymin and path[:, 1].max() <= ymax
        if r["status"] == "reached":
            assert r["success"] is True
            assert r["closed_loop_status"] in ("reached", "collision", "timeout")
            assert r["replay_status"] in ("reached", "collision", "timeout")
            assert r["replay_success"] == (r["replay_status"] == "reached")
            assert r["replay_intimate_people"] <= r["replay_personal_people"]
    assert any(r["status"] == "reached" for r in rows)
    # every planner of the seed plans the same instance (one start, goal, t0)
    assert len({(tuple(r["start"]), tuple(r["goal"]), r["recorded_t0_s"]) for r in rows}) == 1


def test_olm_flag(plaza, capsys):
    base = [
        "plan",
        "--scenario",
        "recorded:my_site/plaza",
        "--seed",
        "0",
        "--planner",
        "cg1",
        "--no-closed-loop",
    ]
    assert main([*base, "--olm", "nonsense"]) == 2
    assert "olm" in capsys.readouterr().err
    costs = {}
    for olm in ("fremen", "mean"):
        main([*base, "--olm", olm, "--json"])
        row = json.loads(capsys.readouterr().out)
        assert row["memory"] == "olm" and f'"olm": "{olm}"' in row["options"]
        costs[olm] = row["eq31_cost"]
    assert costs["fremen"] != costs["mean"]  # another model, another map, another cost


def test_draw_rule(plaza):
    place = rw.recorded_place("my_site", "plaza")
    L = rw.min_separation(place.bounds)
    seen = set()
    for seed in range(4):
        start, goal, t0, info = rw.draw_endpoints(place, seed)
        again = rw.draw_endpoints(place, seed)  # seeded
        assert np.array_equal(np.r_[start, goal, t0], np.r_[again[0], again[1], again[2]])
        person = place.table[place.table["id"] == info.person_id].sort_values("t")
        assert t0 == pytest.approx(person["t"].iloc[0]) and t0 >= place.window[0]
        assert start == pytest.approx(person[["x", "y"]].iloc[0].to_numpy(float))
        assert goal == pytest.approx(person[["x", "y"]].iloc[-1].to_numpy(float))
        assert np.linalg.norm(goal - start) >= L
        assert info.covered and t0 + 3 * np.linalg.norm(goal - start) + 20 <= place.window[1]
        seen.add(info.person_id)
        inst = scenario_entry("recorded:my_site/plaza").instance(seed, memory="ppum")
        assert info.person_id not in set(inst.trajectories["id"])  # the robot takes their place
        assert inst.t_plan == t0 and inst.world.t == t0
        others = inst.trajectories[np.isclose(inst.trajectories["t"], t0)]
        gaps = np.linalg.norm(others[["x", "y"]].to_numpy(float) - start, axis=1)
        assert (gaps >= rw.START_CLEAR_M).all()
    assert len(seen) > 1


def test_olm_sees_the_fit_part_only(plaza):
    place = rw.recorded_place("my_site", "plaza")
    assert place._fit_table["t"].max() < place.window[0]
    t_first = float(place.table["t"].min())
    assert place.window[0] == pytest.approx(t_first + 0.6 * (place.table["t"].max() - t_first))
    a = place.olm("fremen").counts(place.window[0] + 10.0)
    m = place.olm("mean").counts(place.window[0] + 10.0)
    assert a.shape == m.shape == place.grid.shape and np.isfinite(a).all() and m.sum() > 0


def test_fitted_olm_and_recording_are_disk_cached(plaza):
    rw.recorded_place("my_site", "plaza").olm("fremen")
    kinds = {p.parent.name for p in Path(disk_cache.cache_dir()).rglob("*") if p.is_file()}
    assert {"rec", "reccounts", "recolm"} <= kinds


def _bad(folder: Path, text: str) -> None:
    (folder / "my_site" / "bad.csv").write_text(text, encoding="utf-8")


@pytest.mark.parametrize(
    ("text", "cause"),
    [
        ("t,id,x,y\n0,1,0,0\n1,1,nan,0\n", "NaN"),
        ("t,id,x,y\n0,1,0,0\n0,1,1,0\n1,1,2,0\n", "duplicate time stamp"),
        (
            "t,id,x,y\n" + "".join(f"{k},1,{0.1 * k},{0.2 * k % 5}\n" for k in range(400)),
            "too few trajectories",
        ),
        (
            "t,id,x,y\n" + "".join(f"{k},{k % 3},{0.01 * (k % 7)},{0.02 * k}\n" for k in range(300)),
            "smaller than",
        ),
    ],
    ids=["nan", "duplicate", "too-few", "tiny"],
)
def test_bad_recording_exits_2(plaza, capsys, text, cause):
    _bad(plaza, text)
    argv = ["plan", "--scenario", "recorded:my_site/bad", "--seed", "0", "--planner", "astar", "--json"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and cause in err[0] and "bad" in err[0]


def test_missing_scene_names_the_file(plaza, capsys):
    argv = ["plan", "--scenario", "recorded:eth_ucy/nowhere", "--planner", "astar"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "nowhere.txt" in err and "rho-bench data fetch eth_ucy" in err


# ---- the shipped data ------------------------------------------------------------------------------
@pytest.mark.data("atc_20121024/atc-1024-12_test.csv", "atc_20121024/atc-1024-13_test.csv")
def test_atc_plans_only_complete_hours():
    with pytest.raises(ValueError, match="lacks atc-1024-12_train.csv"):
        rw.recorded_place("atc_20121024", "atc-1024-12_test")
    with pytest.raises(ValueError, match="no complete ATC hour before 13"):
        rw.recorded_place("atc_20121024", "atc-1024-13_test")


@pytest.mark.data(
    "atc_20121024/atc-1024-13_test.csv",
    "atc_20121024/atc-1024-13_train.csv",
    "atc_20121024/atc-1024-14_test.csv",
    "atc_20121024/atc-1024-14_train.csv",
    "atc_20121024/localization_grid_white.jpg",
)
def test_atc_hour_map_and_fit():
    place = rw.recorded_place("atc_20121024", "atc-1024-14_test")
    assert place.fit_note.startswith("ATC complete hours 13 ")
    # the clock: s since 00:00 JST (Unix seconds would leave 2e-7 s float64 steps)
    assert place.window[0] == 14 * 3600.0 and place.table["t"].max() <= 15 * 3600.0 + 1.0
    assert place._fit_table["t"].max() < place.window[0]  # earlier hours only
    c = place.obstacles.circles
    assert 20 < c.shape[0] < 500
    walked = np.vstack(
        [place.table[["x", "y"]].to_numpy(float), place._fit_table[["x", "y"]].to_numpy(float)]
    )
    # nobody recorded ever stood in an obstacle's block (its circle's bounding square)
    for x, y, r in c:
        assert not np.any((np.abs(walked[:, 0] - x) < r) & (np.abs(walked[:, 1] - y) < r))
    ids_train = set(np.unique(place.table["id"]))
    assert len(ids_train) > 1000  # the complete hour, not the 10 % _test file (~140 people)


@pytest.mark.data("eth_ucy/biwi_hotel.txt")
def test_eth_ucy_plan_row(capsys):
    argv = [
        "plan",
        "--scenario",
        "recorded:eth_ucy/biwi_hotel",
        "--seed",
        "0",
        "--planner",
        "astar",
        "--json",
    ]
    assert main(argv) == 0
    row = json.loads(capsys.readouterr().out)  # one planner: one row
    assert row["status"] == "reached" and row["memory"] == "truth"
    assert row["recorded_fit"].startswith("first 60%")
    for k in ("travel_time_s", "closed_loop_status", "replay_status", "replay_personal_people"):
        assert k in row


@pytest.mark.data(
    "edinburgh_forum/tracks.24Aug.txt", "edinburgh_forum/tracks.01Jul.txt", "edinburgh_forum/tracks.01Aug.txt"
)
def test_edinburgh_leaves_the_day_out():
    place = rw.recorded_place("edinburgh_forum", "tracks.24Aug")
    assert place.fit_note == "Edinburgh days 01Aug,01Jul"
    assert all("24Aug" not in str(k) for k in place.fit_key)
    assert len(place._fit_spans) == 2
