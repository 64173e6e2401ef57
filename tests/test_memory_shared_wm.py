"""One tracker for a line-up: memories sharing a working memory hold the maps their own would hold."""

import numpy as np
import pytest

from memory import (
    PPUM,
    PUM,
    FreMEn,
    Grid,
    MultiTargetTracker,
    OfflineMemory,
    OfflineOnly,
    SharedWorkingMemory,
    WorkingMemory,
    share_working_memories,
)

GRID = Grid((0.0, 0.0), 0.5, (40, 40))


def olm():
    rng = np.random.default_rng(3)
    frames = rng.poisson(0.05, (30, *GRID.shape)).astype(float)
    return OfflineMemory(GRID, FreMEn(order=1, n_periods=4).fit(np.arange(30.0), frames))


def line_up(o):
    """PUM and PPUM readings of every BPA, both balance rules, with and without ageing, and the OLM."""

    def wm():
        return WorkingMemory(GRID, person_sigma=0.5)

    mems = {"olm": OfflineOnly(o), "pum": PUM(o, tau=20.0, working_memory=wm())}
    for mode, normaliser in (
        ("normalized", "own"),
        ("normalized", "shared"),
        ("occupancy", "own"),
        ("peak", "own"),
    ):
        for rule in ("paper", "mean"):
            for tau in (None, 30.0):
                name = f"{mode}-{normaliser}-{rule}-{tau}"
                mems[name] = PPUM(
                    o,
                    mode=mode,
                    normaliser=normaliser,
                    balance_rule=rule,
                    ageing_tau=tau,
                    working_memory=wm(),
                )
    return mems


def scans(steps=25):
    """A walking crowd seen through a view that moves (part of the map, once all of it, once nothing)."""
    rng = np.random.default_rng(11)
    start = rng.uniform(2.0, 18.0, (30, 2))
    vel = rng.normal(0.0, 0.6, (30, 2))
    for k in range(steps):
        t = 0.5 * k
        people = np.clip(start + vel * t, 0.1, 19.9)
        if k == 7:
            fov = np.ones(GRID.shape, bool)
        else:
            fov = GRID.disc_mask([4.0 + 0.5 * k, 10.0], 6.0)
        seen = people[fov[tuple(GRID.world_to_index(people).T)]]
        det = np.clip(seen + rng.normal(0.0, 0.05, seen.shape), 0.01, 19.99)
        if k == 12:
            det = np.zeros((0, 2))
        yield det, fov, t


@pytest.mark.parametrize("kernels", ["c", "numpy"])
def test_a_shared_working_memory_gives_each_memory_the_maps_of_its_own(monkeypatch, kernels):
    if kernels == "numpy":
        monkeypatch.setenv("RHO_BENCH_MEMORY_KERNELS", "numpy")
    o = olm()
    own, shared = line_up(o), line_up(o)
    assert share_working_memories(shared.values()) == 2  # the PUM alone, the 16 PPUMs together
    ppums = [m for m in shared.values() if isinstance(m, PPUM)]
    assert all(m.wm is ppums[0].wm for m in ppums) and isinstance(ppums[0].wm, SharedWorkingMemory)
    assert shared["pum"].wm is not ppums[0].wm
    steps = []
    real_step = MultiTargetTracker.step

    def counted(self, z, t):
        steps.append(id(self))
        return real_step(self, z, t)

    monkeypatch.setattr(MultiTargetTracker, "step", counted)
    n = 0
    for det, fov, t in scans():
        n += 1
        for mems in (own, shared):
            for m in mems.values():
                m.observe(det, fov, t)
        for q in (t, t + 3.0):
            for name in own:
                a, b = own[name].estimate(q).values, shared[name].estimate(q).values
                assert np.array_equal(a, b), (name, t, float(np.max(np.abs(a - b))))
                assert np.array_equal(own[name].distribution(q).values, shared[name].distribution(q).values)
    # own: 17 trackers step at every scan; shared: 2 trackers
    assert len(steps) == n * (17 + 2)
    assert ppums[0].wm.tracks.ids.size > 0  # the crowd was tracked, so the comparison held something


def test_a_shared_working_memory_refuses_two_feeds_at_one_time():
    o = olm()
    a, b = PPUM(o), PPUM(o, mode="occupancy")
    share_working_memories([a, b])
    fov = np.ones(GRID.shape, bool)
    a.observe(np.array([[5.0, 5.0]]), fov, 1.0)
    b.observe(np.array([[5.0, 5.0]]), fov, 1.0)  # the same step: already done
    with pytest.raises(ValueError, match="working_memory: shared by memories fed different detections"):
        a.observe(np.array([[6.0, 5.0]]), fov, 1.0)


def test_memories_that_observed_or_differ_keep_their_own_working_memory():
    o = olm()
    fresh = [PPUM(o), PPUM(o, mode="peak")]
    wider = PPUM(o, working_memory=WorkingMemory(GRID, person_sigma=0.5))
    other_tracker = PPUM(o, working_memory=WorkingMemory(GRID, tracker=MultiTargetTracker(birth_hits=1)))
    used = PPUM(o)
    used.observe(np.array([[5.0, 5.0]]), np.ones(GRID.shape, bool), 0.0)
    mems = [*fresh, wider, other_tracker, used]
    before = [m.wm for m in mems]
    assert share_working_memories(mems) == 4
    assert fresh[0].wm is fresh[1].wm and isinstance(fresh[0].wm, SharedWorkingMemory)
    assert [m.wm for m in mems[2:]] == before[2:]
    # the shared tracker keeps the settings the memories had
    tr = fresh[0].wm.tracker
    assert (tr.r, tr.gate, tr.birth_hits) == (before[0].tracker.r, before[0].tracker.gate, 3)
