"""The paper's published numbers (Tables I–IV), for side-by-side comparison, and which of our
scenarios each of its experiments is (the report's one table of scenario names).

Source: ``paper/000_6bc40661acee7d99.txt`` (the LaTeX source), tables ``tab:1`` .. ``tab:4``.
Travel times in s, RMSE dimensionless (normalised maps), T_s as a fraction (0.169 = 16.90 %).
"""

from __future__ import annotations

__all__ = [
    "TABLE_I",
    "TABLE_II",
    "TABLE_II_TS",
    "TABLE_III",
    "TABLE_III_TS",
    "TABLE_IV_TS",
    "CASE1_SCENARIOS",
    "CASE1_PREFIX",
    "CASE2_SCENARIO",
    "CASE2_PREFIX",
    "CASE3_PREFIX",
    "CASE3_CORRIDOR",
    "CASE3_CITY",
    "PLANNING_PREFIXES",
    "REAL_OLM_TITLES",
    "table_i",
]

#: Case 1 (Table I): (protocol, anomaly label) → scenario name.
CASE1_SCENARIOS: dict[tuple[str, str], str] = {
    ("robot", "Anomaly 1"): "case1-anomaly1",
    ("robot", "Anomaly 2"): "case1-anomaly2",
    ("paper", "Anomaly 1"): "case1-anomaly1-paper",
    ("paper", "Anomaly 2"): "case1-anomaly2-paper",
    ("paper-symmetric", "Anomaly 1"): "case1-anomaly1-paper-symmetric",
    ("paper-symmetric", "Anomaly 2"): "case1-anomaly2-paper-symmetric",
}
#: Case 2 (Table II): the scenario of the paper's crowd sizes.
CASE2_SCENARIO = "case2"
#: Case 3.1 (Table III) and Case 3.2 (Table IV).
CASE3_CORRIDOR = "case3-corridor"
CASE3_CITY = "case3-city"
#: Name prefixes of each case's scenarios (variants included: ``case2-roaming``, the Case 1 protocols).
CASE1_PREFIX, CASE2_PREFIX, CASE3_PREFIX = "case1", "case2", "case3"
#: The planning cases (2 and 3), by name prefix.
PLANNING_PREFIXES: tuple[str, ...] = (CASE2_PREFIX, CASE3_PREFIX)

#: Table I: average RMSE over 80 s per memory, for Anomaly 1 and Anomaly 2.
TABLE_I: dict[str, dict[str, float]] = {
    "olm": {"case1-anomaly1": 0.0118, "case1-anomaly2": 0.0112},
    "pum": {"case1-anomaly1": 0.0098, "case1-anomaly2": 0.0086},
    "ppum": {"case1-anomaly1": 0.0076, "case1-anomaly2": 0.0083},
}

#: Table II: average estimated travel time (s) over 30 tests, per planner and crowd size.
TABLE_II: dict[str, dict[int, float]] = {
    "cg1": {30: 106.23, 60: 141.24, 100: 179.51},
    "cg2": {30: 106.31, 60: 131.5, 100: 163.09},
    "astar": {30: 118.52, 60: 153.63, 100: 212.22},
    "rho": {30: 88.28, 60: 97.23, 100: 111.59},
}
#: Table II: T_s = (T_ben − T_RHO) / T_ben of RHO against each benchmark.
TABLE_II_TS: dict[str, dict[int, float]] = {
    "cg1": {30: 0.1690, 60: 0.3116, 100: 0.3783},
    "cg2": {30: 0.1695, 60: 0.2606, 100: 0.3157},
    "astar": {30: 0.2551, 60: 0.3671, 100: 0.4741},
}

#: Table III (Case 3.1): estimated travel time (s) at 5, 10, 15, 20 min (CG1, CG2 on their memories).
TABLE_III: dict[str, dict[int, float]] = {
    "cg1": {5: 192.1, 10: 181.63, 15: 98.29, 20: 94.54},
    "cg2": {5: 120.3, 10: 131.63, 15: 70.69, 20: 73.77},
    "astar": {5: 278.78, 10: 272.38, 15: 176.29, 20: 165.95},
    "rho": {5: 78.24, 10: 77.26, 15: 60.03, 20: 64.62},
}
#: Table III: T_s of RHO against each benchmark per period, and the average (key 0).
TABLE_III_TS: dict[str, dict[int, float]] = {
    "cg1": {5: 0.5927, 10: 0.5746, 15: 0.3875, 20: 0.3165, 0: 0.4678},
    "cg2": {5: 0.3492, 10: 0.3854, 15: 0.1508, 20: 0.1240, 0: 0.2524},
    "astar": {5: 0.7119, 10: 0.7421, 15: 0.6595, 20: 0.6106, 0: 0.6810},
}

#: Table IV (Case 3.2): average T_s of RHO+PPUM against each benchmark per number of observed
#: anomalies N_a (CG1 on OLM, CG2 on PUM).
TABLE_IV_TS: dict[str, dict[int, float]] = {
    "cg1": {0: 0.1267, 5: 0.2945, 10: 0.3690, 15: 0.4351, 20: 0.4877},
    "cg2": {0: 0.1123, 5: 0.1573, 10: 0.2341, 15: 0.2665, 20: 0.3766},
    "astar": {0: 0.2490, 5: 0.3323, 10: 0.4421, 15: 0.4939, 20: 0.5223},
}

#: The real-OLM scenarios (task ``real-olm``) and the title of their report table.
REAL_OLM_TITLES = {
    "atc-hours": (
        "ATC 24 Oct 2012: OLMs fitted on 09:00–15:00, scored per hour (_test files, ~10 % of people)"
    ),
    "edinburgh-days": "Edinburgh Forum: OLMs fitted on two days, scored on the held-out third",
}


def table_i(memory: str, scenario: str) -> float | None:
    """Table I's average RMSE of ``memory`` for the anomaly of Case 1 scenario ``scenario`` (any
    protocol: the paper printed one column per anomaly), ``None`` if the paper has no such cell."""
    cell = {s: k for k, s in CASE1_SCENARIOS.items()}.get(scenario)
    if cell is None:
        return None
    return TABLE_I.get(memory, {}).get(CASE1_SCENARIOS[("robot", cell[1])])
