"""Bad input never crashes the memory package: it raises a ValueError / TypeError naming the argument.

Part 1: one test per finding of the fuzz of the public API (each failed on main before the fix).
Part 2: property-based (hypothesis): generated bad values (wrong shapes and types, NaN, inf,
negative, huge) thrown at the public API; every call either returns or raises ``ValueError`` /
``TypeError`` whose message starts with ``"<argument>:"`` — never any other exception.
"""

from __future__ import annotations

import inspect
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from memory import (
    PPUM,
    PUM,
    DensityMap,
    FreMEn,
    Grid,
    KalmanCV,
    MultiTargetTracker,
    OfflineMemory,
    OfflineOnly,
    StaticCounts,
    Tracks,
    WorkingMemory,
    as_points,
    atc,
    balance,
    combine,
    dempster,
    kalman,
    normalize,
    occupancy_bpa,
    occupancy_density,
    rasterize_gmm,
    rasterize_gmm_dense,
    source_weight,
    truncation_loss,
)
from memory._checks import MAX_GRID_CELLS, ArgumentTypeError

GRID = Grid((0.0, 0.0), 1.0, (10, 10))
FOV = np.ones(GRID.shape, bool)


def _olm() -> OfflineMemory:
    return OfflineMemory(GRID, StaticCounts(np.full(GRID.shape, 0.1)))


def _tracks(positions=((2.0, 3.0), (5.0, 5.0))) -> Tracks:
    p = np.asarray(positions, float)
    n = p.shape[0]
    return Tracks(np.arange(n), p, np.zeros((n, 2)), np.tile(np.eye(2) * 0.01, (n, 1, 1)), 0.0)


# ---- part 1: the findings ---------------------------------------------------------------------


def test_balance_mismatched_shapes_names_argument():
    with pytest.raises(ValueError, match=r"^m_f: shape \(4,\) does not broadcast"):
        balance(np.zeros(3), np.zeros(4), 0.7)


def test_combine_mismatched_shapes_names_argument():
    with pytest.raises(ValueError, match=r"^m_f: shape \(4,\)"):
        combine(np.zeros(3), np.zeros(4), 0.7)
    with pytest.raises(ValueError, match=r"^w_s: shape \(5,\)"):
        combine(np.zeros(3), np.zeros(3), np.full(5, 0.7))


def test_dempster_mismatched_shapes_names_argument():
    with pytest.raises(ValueError, match=r"^b: shape \(4,\) does not broadcast against a \(3,\)"):
        dempster(np.zeros(3), np.zeros(4))


def test_broadcastable_shapes_still_broadcast():
    # (3, 1) against (1, 4): the in-place sum of the balance step used to refuse this
    out = combine(np.full((3, 1), 0.3), np.full((1, 4), 0.6), 0.8)
    assert out.shape == (3, 4)
    assert out[0, 0] == pytest.approx(float(combine(0.3, 0.6, 0.8)))


def test_grid_three_dimensional_shape_names_shape():
    with pytest.raises(ValueError, match=r"^shape: must be two integers"):
        Grid((0.0, 0.0), 1.0, (2, 3, 4))


def test_source_weight_array_gamma_names_gamma():
    with pytest.raises(
        ValueError, match=r"^gamma: must be a finite scalar < 0 \(1/m²\), got array of shape \(3,\)"
    ):
        source_weight(0.1, np.array([-1.0, -2.0, -3.0]))


def test_observe_tracks_nan_positions_names_argument():
    with pytest.raises(ValueError, match=r"^positions: must be finite"):
        Tracks(np.arange(1), np.array([[np.nan, 1.0]]), np.zeros((1, 2)), np.eye(2)[None] * 0.01, 0.0)
    tr = _tracks()
    tr.positions[0, 0] = np.nan  # changed in place after it was checked
    for mem in (PPUM(_olm()), PUM(_olm()), OfflineOnly(_olm())):
        with pytest.raises(ValueError, match=r"^tracks: positions and covariances must be finite"):
            mem.observe_tracks(tr, FOV, 0.0)


def test_from_bounds_infinite_bound_is_a_named_value_error():
    with pytest.raises(ValueError, match=r"^xmax: must be a finite number"):
        Grid.from_bounds(0.0, np.inf, 0.0, 1.0, 1.0)


def test_from_bounds_absurd_size_is_bounded():
    with pytest.raises(ValueError, match=r"^cell: .*MAX_GRID_CELLS"):
        Grid.from_bounds(0.0, 1e6, 0.0, 1e6, 1e-3)
    with pytest.raises(ValueError, match=r"^cell: .*MAX_GRID_CELLS"):
        Grid.from_bounds(-1e308, 1e308, 0.0, 1.0, 1.0)  # the width itself overflows
    with pytest.raises(ValueError, match=r"^shape: .*MAX_GRID_CELLS"):
        Grid((0.0, 0.0), 1.0, (MAX_GRID_CELLS, 2))
    assert Grid.from_bounds(0.0, 4000.0, 0.0, 5000.0, 1.0).shape == (5000, 4000)  # at the limit


def test_wrong_type_is_a_type_error_that_is_also_a_value_error():
    with pytest.raises(TypeError, match=r"^cell: must be a real number"):
        Grid((0.0, 0.0), "1", (2, 2))
    assert issubclass(ArgumentTypeError, ValueError)


# ---- part 2: property-based -------------------------------------------------------------------

_SPECIAL = [
    np.nan, np.inf, -np.inf, -1.0, 0.0, -1e308, 1e308, 1e300, 1e-320, 10**30, -(10**30), True, None,
    "x", "", 1j, object(), [], [1.0], [1.0, 2.0, 3.0], [[1.0, 2.0], [3.0]], {"a": 1}, np.array([]),
]  # fmt: skip

_any_float = st.floats(allow_nan=True, allow_infinity=True)
_bad_scalars = st.one_of(st.sampled_from(_SPECIAL), _any_float, st.integers(-(10**25), 10**25))
_bad_arrays = hnp.arrays(
    dtype=st.sampled_from([np.float64, np.float32, np.int64, np.bool_]),
    shape=hnp.array_shapes(min_dims=0, max_dims=4, min_side=0, max_side=4),
)
_bad_float_arrays = hnp.arrays(
    dtype=np.float64,
    shape=hnp.array_shapes(min_dims=0, max_dims=3, min_side=0, max_side=11),
    elements=_any_float,
)


def _mutations(v):
    """Near-valid variants of a valid value ``v``: the inputs that get deepest into the code."""
    out = [v]
    if isinstance(v, (float, int)) and not isinstance(v, bool):
        out += [-v, v * 1e300, np.nan, np.inf, -np.inf, np.array([v, v]), str(v)]
    elif isinstance(v, np.ndarray) and v.dtype.kind == "f" and v.size:
        for val in (np.nan, np.inf, -np.inf, -1.0, 1e308, 1e-300):
            w = v.copy()
            w.flat[-1] = val
            out.append(w)
        out += [-v, v * 1e300, v[..., :-1], v[None], v.reshape(-1), v.astype(str), v.astype(object)]
    elif isinstance(v, np.ndarray) and v.dtype == bool:
        out += [v[:-1], v.astype(float) * 2.0, v.astype(float) * np.nan, v.astype(str)]
    elif isinstance(v, tuple) and all(isinstance(x, (int, float)) for x in v):
        out += [v[:-1], (*v, v[-1]), tuple(-np.asarray(v, float)), tuple(np.asarray(v, float) * 1e300)]
    elif isinstance(v, (tuple, list)):
        out += [v[:0], [*v, *v], [str(x) + "x" for x in v], [-(x if isinstance(x, int) else 1) for x in v]]
    return st.sampled_from(out)


def _fitted() -> FreMEn:
    t = np.arange(12) * 600.0
    return FreMEn(order=1, n_periods=3).fit(
        t, np.ones((12, 3, 4)) * (1.0 + np.cos(t / 3600.0))[:, None, None]
    )


def _stepped_ppum() -> PPUM:
    p = PPUM(_olm(), working_memory=WorkingMemory(GRID, MultiTargetTracker(birth_hits=1)))
    p.observe([[2.0, 3.0]], FOV, 0.0)
    return p


_MISSING_DATA = str(Path("/nonexistent/rho-bench-data"))

# (label, call, valid keyword arguments, extra names a message may start with)
TARGETS = [
    ("Grid", Grid, dict(origin=(0.0, 0.0), cell=1.0, shape=(10, 10)), ()),
    ("Grid.from_bounds", Grid.from_bounds, dict(xmin=0.0, xmax=10.0, ymin=-2.0, ymax=3.0, cell=0.5), ()),
    ("Grid.disc_mask", GRID.disc_mask, dict(center=np.array([3.0, 4.0]), radius=2.0), ()),
    (
        "Grid.sector_mask",
        GRID.sector_mask,
        dict(center=np.array([3.0, 4.0]), heading=0.3, fov=1.0, radius=5.0),
        (),
    ),
    ("Grid.world_to_index", GRID.world_to_index, dict(points=np.array([[1.0, 2.0]]), clip=False), ()),
    ("Grid.index_to_world", GRID.index_to_world, dict(index=np.array([[1, 2]])), ()),
    ("Grid.contains", GRID.contains, dict(points=np.array([[1.0, 2.0]])), ()),
    ("DensityMap", DensityMap, dict(grid=GRID, values=np.full(GRID.shape, 0.5), t=1.0), ()),
    (
        "DensityMap.value",
        DensityMap(GRID, np.ones(GRID.shape)).value,
        dict(points=np.array([[1.0, 2.0]])),
        (),
    ),
    (
        "DensityMap.with_values",
        DensityMap(GRID, np.ones(GRID.shape)).with_values,
        dict(values=np.ones(GRID.shape), t=2.0),
        (),
    ),
    ("as_points", as_points, dict(points=np.array([[1.0, 2.0]])), ()),
    ("source_weight", source_weight, dict(mean_variance=0.01, gamma=-1.0), ()),
    ("balance", balance, dict(m_s=np.full(4, 0.3), m_f=np.full(4, 0.6), w_s=0.8, rule="paper"), ()),
    (
        "combine",
        combine,
        dict(m_s=np.full(4, 0.3), m_f=np.full(4, 0.6), w_s=np.full(4, 0.8), rule="mean"),
        (),
    ),
    ("dempster", dempster, dict(a=np.full(4, 0.3), b=np.full(4, 0.6)), ()),
    ("occupancy_bpa", occupancy_bpa, dict(density=np.full(4, 0.3), rho_c=0.5), ()),
    ("occupancy_density", occupancy_density, dict(mass=np.full(4, 0.3), rho_c=0.5, rho_max=5.4), ()),
    ("normalize", normalize, dict(values=np.full(4, 0.3)), ()),
    ("truncation_loss", truncation_loss, dict(n_sigma=4.0, correlated=False), ()),
    (
        "rasterize_gmm",
        rasterize_gmm,
        dict(
            grid=GRID,
            means=np.array([[2.0, 3.0], [5.0, 5.0]]),
            covs=np.array([np.eye(2) * 0.3, [[0.5, 0.2], [0.2, 0.4]]]),
            weights=np.array([1.0, 2.0]),
            n_sigma=4.0,
        ),
        (),
    ),
    (
        "rasterize_gmm_dense",
        rasterize_gmm_dense,
        dict(
            grid=GRID, means=np.array([[2.0, 3.0]]), covs=np.array([np.eye(2) * 0.3]), weights=np.array([1.0])
        ),
        (),
    ),
    ("FreMEn", FreMEn, dict(order=2, n_periods=4, t_max=3600.0), ()),
    (
        "FreMEn.fit",
        FreMEn(order=1, n_periods=3).fit,
        dict(times=np.arange(6) * 60.0, counts=np.ones((6, 2, 3))),
        (),
    ),
    ("FreMEn.predict", _fitted().predict, dict(t=1234.5), ()),
    ("kalman.cv_model", kalman.cv_model, dict(dt=0.1, q=0.5), ()),
    (
        "kalman.predict",
        kalman.predict,
        dict(x=np.zeros((2, 4)), p=np.tile(np.eye(4), (2, 1, 1)), dt=0.1, q=0.5),
        (),
    ),
    (
        "kalman.update",
        kalman.update,
        dict(x=np.zeros((2, 4)), p=np.tile(np.eye(4), (2, 1, 1)), z=np.ones((2, 2)), r=0.1),
        (),
    ),
    ("kalman.innovation", kalman.innovation, dict(p=np.tile(np.eye(4), (2, 1, 1)), r=0.1), ()),
    ("KalmanCV", KalmanCV, dict(position=np.array([1.0, 2.0]), r=0.1, q=0.5, velocity_std=1.5), ()),
    ("KalmanCV.update", KalmanCV(np.array([1.0, 2.0])).update, dict(z=np.array([1.1, 2.0])), ()),
    ("KalmanCV.predict", KalmanCV(np.array([1.0, 2.0])).predict, dict(dt=0.1), ()),
    (
        "MultiTargetTracker",
        MultiTargetTracker,
        dict(r=0.1, q=0.5, gate=13.82, birth_hits=3, death_misses=3, velocity_std=1.5),
        (),
    ),
    (
        "MultiTargetTracker.step",
        lambda **kw: MultiTargetTracker().step(**kw),
        dict(detections=np.array([[1.0, 2.0]]), t=0.0),
        (),
    ),
    (
        "Tracks",
        Tracks,
        dict(
            ids=np.arange(2),
            positions=np.ones((2, 2)),
            velocities=np.zeros((2, 2)),
            covariances=np.tile(np.eye(2) * 0.01, (2, 1, 1)),
            t=0.0,
        ),
        (),
    ),
    ("WorkingMemory", WorkingMemory, dict(grid=GRID, tracker=None, n_sigma=4.0, person_sigma=0.2), ()),
    (
        "WorkingMemory.update",
        lambda **kw: WorkingMemory(GRID).update(**kw),
        dict(detections=np.array([[1.0, 2.0]]), fov=FOV, t=0.0),
        (),
    ),
    (
        "WorkingMemory.update_tracks",
        lambda **kw: WorkingMemory(GRID).update_tracks(**kw),
        dict(tracks=_tracks(), fov=FOV, t=0.0),
        (),
    ),
    ("StaticCounts", StaticCounts, dict(counts=np.ones(GRID.shape)), ()),
    (
        "OfflineMemory",
        OfflineMemory,
        dict(grid=GRID, model=StaticCounts(np.ones(GRID.shape)), time_step=60.0),
        (),
    ),
    ("OfflineMemory.counts", _olm().counts, dict(t=3.0), ()),
    ("OfflineOnly", OfflineOnly, dict(olm=_olm(), mode="occupancy", rho_c=0.5, name="x"), ()),
    (
        "PUM",
        PUM,
        dict(olm=_olm(), tau=10.0, mode="normalized", rho_c=0.5, working_memory=None, name=None),
        (),
    ),
    (
        "PPUM",
        PPUM,
        dict(
            olm=_olm(),
            gamma=-1.0,
            mode="normalized",
            rho_c=0.5,
            ageing_tau=5.0,
            working_memory=None,
            name=None,
            balance_rule="paper",
            normaliser="own",
        ),
        (),
    ),
    (
        "PPUM.observe",
        lambda **kw: PPUM(_olm()).observe(**kw),
        dict(detections=np.array([[1.0, 2.0]]), fov=FOV, t=0.0),
        (),
    ),
    (
        "PUM.observe",
        lambda **kw: PUM(_olm(), mode="occupancy").observe(**kw),
        dict(detections=np.array([[1.0, 2.0]]), fov=FOV, t=0.0),
        (),
    ),
    (
        "OfflineOnly.observe",
        lambda **kw: OfflineOnly(_olm()).observe(**kw),
        dict(detections=np.array([[1.0, 2.0]]), fov=FOV, t=0.0),
        (),
    ),
    (
        "PPUM.observe_tracks",
        lambda **kw: PPUM(_olm(), mode="occupancy").observe_tracks(**kw),
        dict(tracks=_tracks(), fov=FOV, t=0.0),
        (),
    ),
    ("PPUM.estimate", _stepped_ppum().estimate, dict(t=1.0), ()),
    ("PPUM.distribution", _stepped_ppum().distribution, dict(t=1.0), ()),
    ("PUM.counts", PUM(_olm()).counts, dict(t=1.0), ()),
    ("OfflineOnly.estimate", OfflineOnly(_olm()).estimate, dict(t=1.0), ()),
    ("atc.hour_start", atc.hour_start, dict(hour=13), ()),
    ("atc.atc_grid", atc.atc_grid, dict(cell=1.0), ()),
    ("atc.atc_files", atc.atc_files, dict(hours=[13], parts=("test",), data_dir=_MISSING_DATA), ()),
    (
        "atc.atc_counts",
        atc.atc_counts,
        dict(
            grid=atc.atc_grid(2.0),
            bin_s=60.0,
            hours=(13,),
            parts=("test",),
            data_dir=_MISSING_DATA,
            max_gap=2.0,
            last_sample_s=1.0,
        ),
        (),
    ),
]

_HEAD = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*):")


def _allowed_names(call, kwargs, extra) -> set[str]:
    return set(kwargs) | set(extra)


def _check_call(label, call, kwargs, extra):
    """Call; a result is fine, so is a ValueError/TypeError naming an argument; nothing else is."""
    try:
        call(**kwargs)
    except (ValueError, TypeError) as e:
        m = _HEAD.match(str(e))
        names = _allowed_names(call, kwargs, extra)
        assert m and m.group(1) in names, (
            f"{label}: {type(e).__name__}({str(e)!r}) does not start with an argument name {sorted(names)}"
        )


@pytest.mark.parametrize("target", TARGETS, ids=[t[0] for t in TARGETS])
def test_valid_arguments_work(target):
    label, call, kwargs, _ = target
    if label in ("atc.atc_files", "atc.atc_counts"):
        with pytest.raises(ValueError, match="^data_dir: ATC data missing"):
            call(**kwargs)
    else:
        call(**kwargs)


def test_targets_cover_every_parameter():
    for label, call, kwargs, _ in TARGETS:
        if label.endswith(
            ("observe", "observe_tracks", ".step", ".update", ".update_tracks")
        ) and "<lambda>" in str(call):
            continue
        params = [
            p.name
            for p in inspect.signature(call).parameters.values()
            if p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL) and not p.name.startswith("_")
        ]
        if label == "as_points":
            params.remove("name")  # the label its messages carry, not data
        assert set(params) <= set(kwargs), f"{label}: parameters {set(params) - set(kwargs)} not exercised"


_SETTINGS = settings(max_examples=600, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@_SETTINGS
@given(data=st.data())
def test_bad_input_raises_named_errors_only(data):
    label, call, valid, extra = data.draw(st.sampled_from(TARGETS), label="target")
    names = sorted(valid)
    bad = data.draw(st.sets(st.sampled_from(names), min_size=1, max_size=min(2, len(names))), label="args")
    kwargs = dict(valid)
    for name in sorted(bad):
        v = valid[name]
        kwargs[name] = data.draw(
            st.one_of(_mutations(v), _bad_scalars, _bad_arrays, _bad_float_arrays), label=name
        )
    _check_call(label, call, kwargs, extra)


@settings(max_examples=150, deadline=None)
@given(
    a=_bad_float_arrays,
    b=_bad_float_arrays,
    w=st.one_of(_bad_float_arrays, _any_float),
)
def test_fusion_on_arbitrary_arrays(a, b, w):
    for label, call, kw in (
        ("balance", balance, dict(m_s=a, m_f=b, w_s=w)),
        ("combine", combine, dict(m_s=a, m_f=b, w_s=w)),
        ("dempster", dempster, dict(a=a, b=b)),
    ):
        _check_call(label, call, kw, ())
