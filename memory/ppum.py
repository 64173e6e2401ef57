"""PPUM (Algorithm 1): per-cell working-memory evidence fused with the OLM's prediction.

The protocol every memory follows (``estimate``, ``distribution``, ``observe``, the BPA modes and
the tracker warm-up) is :mod:`memory.crowd_memory`'s.

How PPUM fuses (our reading of Algorithm 1, see the report's fidelity section): each cell keeps its latest WM
evidence — the WM's people in the cell (and, for the printed ``normalized`` reading, its p̂_s), the
sensor weight w_s = (e^{Σγ} + 1)/2 of that observation and its time — and is overwritten when the
cell is seen again. ``estimate(t)`` fuses that evidence with the OLM's prediction *at t* by
:func:`memory.fusion.combine`; never-seen cells return the OLM.

``normalized`` mode has two normalisers (``PPUM(normaliser=...)``):

- ``"own"`` (the default, eq. 14 as printed): each source is normalised on its own over the whole
  grid M (Remark 1). The OLM's map is m_f = p̂_f(t) = c_OLM(t) / Σ_M c_OLM(t); the WM's, at each scan,
  is the equal-weight mixture (w_i = 1/n_p, eq. 12) rasterised on the grid and divided by its sum
  over the grid, m_s = p̂_s = c_WM / Σ_M c_WM (:meth:`memory.WorkingMemory.probability`; the 1/n_p
  cancels in the ratio). Eq. 25–26 balance and eq. 30 combines them cell by cell, and **nothing
  follows**: no renormalisation, no rescaling. On masses ~ 1/cells eq. 30 returns about the product
  of its inputs, so fused cells hold far less than unfused ones; that is the printed method.
  Where the paper is silent we chose, by a written rule (ours, not the paper's; the rule: where the
  text names a set or an operation, take it as written, else keep the sensor's evidence local):
  *the WM's normaliser* — Remark 1 sums over M, the whole workspace, for both layers, so the WM's
  sum runs over the whole grid (mass of the mixture that falls outside the view — also that of a
  track the tracker still carries after its person left the view — counts in it), not over the
  field of view (that other reading is not implemented); *which cells carry WM evidence* — the
  cells in view at the scan (Algorithm 1 fuses "the overlaying area of m_s and m_f"), each keeping
  the p̂_s of the last scan that stored it; *a cell never in view* holds the OLM's p̂_f(t) (there
  is no WM evidence to fuse); *nobody tracked* (n_p = 0, eq. 14 reads 0/0) — p̂_s = 0 on the cells
  in view.
- ``"shared"`` (ours, the former default): both sources are put in Remark-1 units with one common
  normaliser N(t) = max(Σ OLM counts(t), Σ WM evidence counts) — the OLM's map is then exactly its
  p̂_f, and a person seen by the sensor weighs as much as a person predicted by the OLM (the paper
  divides the WM by its own n_p instead). Because eq. 30 on masses ~ 1/cells returns about their
  product, the fused cells are then rescaled to hold the mass of the weighted average
  m̄ = w_s m_s + w_f m_f (eq. 25) over them: eq. 30 decides the shape within the observed cells,
  eq. 25 how much of the map they hold. Neither the shared normaliser nor the rescale is in the paper.

``peak`` mode: both sources are divided by one common peak c_peak(t) = max(max_cells c_OLM(t),
max_cells c_WM evidence) (people per cell), so masses span [0, 1] and a person seen weighs as much
as a person predicted; eq. 26 and eq. 30 are applied as they are, with no rescaling (unlike
``normalized`` mode, eq. 30 then acts on masses of order 1, as the paper's Fig. 3 draws it).

PPUM with evidence ageing (``ageing_tau``, past the paper): the fused mass of a cell relaxes to
the OLM's with time constant τ since the cell was last seen: m = m_f + e^{−age/τ} (m' − m_f).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from memory import _checks as ck
from memory import _kernels
from memory.crowd_memory import _check_mode, _Observing
from memory.fusion import check_rule, combine_unchecked, source_weight
from memory.grid import DensityMap
from memory.offline import OfflineMemory
from memory.working import WorkingMemory

__all__ = ["PPUM", "NORMALISERS"]

#: PPUM's normalisers in ``normalized`` mode: ``own`` (eq. 14 as printed) and ``shared`` (ours).
NORMALISERS: tuple[str, ...] = ("own", "shared")


class PPUM(_Observing):
    """PPUM: per-cell WM evidence fused with the OLM's prediction at the query time (Algorithm 1).

    Parameters
    ----------
    olm : OfflineMemory
    gamma : float
        γ of eq. 29 (1/m²), < 0. The paper gives no value (nor a rule) for γ. Default −1 /m²,
        *our* choice by the unit rule: γ = −1 in the unit Σ is measured in (m²), adding no scale of
        ours, so that w_s = (e^{−Σ / 1 m²} + 1)/2 — the sensor's extra trust w_s − ½ falls by e at
        Σ = 1 m² (a track known to about a metre); Kalman tracks (Σ ≈ 0.01 m²) get w_s ≈ 0.995.
    mode : {"normalized", "occupancy", "peak"}
        BPA (see the module docstring). Default "normalized" (the paper's eq. 19).
    rho_c : float
        Crowding density for the occupancy BPA (people/m²), default 0.5.
    ageing_tau : float, optional
        If given (s, > 0), stale fused cells relax to the OLM with this time constant.
    working_memory : WorkingMemory, optional
        Default: a ``WorkingMemory`` on the OLM's grid with the default tracker.
    name : str, optional
        Default "ppum", with "-occupancy" / "-peak", "-ageing" and/or "-mean-balance" appended as
        they apply.
    balance_rule : {"paper", "mean"}
        Eq. 26 as printed (default) or the opt-in reading m_f' = 2 m̄ − m_s
        (see :func:`memory.fusion.balance`).
    normaliser : {"own", "shared"}
        ``normalized`` mode only. ``"own"`` (default): eq. 14 as printed, each source normalised on
        its own, eq. 25–30 and nothing after. ``"shared"`` (ours): one normaliser for both sources
        and the eq. 25 rescale of the fused cells (see the module docstring). The name gets
        "-shared" appended.

    Raises
    ------
    ValueError
        A bad ``gamma``, ``mode``, ``rho_c``, ``ageing_tau``, ``balance_rule`` or ``normaliser``
        (``"shared"`` outside ``normalized`` mode), named in the message.
    """

    base_name = "ppum"

    def __init__(
        self,
        olm: OfflineMemory,
        gamma: float = -1.0,
        mode: str = "normalized",
        rho_c: float = 0.5,
        ageing_tau: float | None = None,
        working_memory: WorkingMemory | None = None,
        name: str | None = None,
        balance_rule: str = "paper",
        normaliser: str = "own",
    ) -> None:
        _check_mode(mode, rho_c)  # before ``mode`` goes into the default name
        if not isinstance(normaliser, str):
            got = ck.describe(normaliser)
            raise ck.ArgumentTypeError(f"normaliser: must be one of {NORMALISERS}, got {got}")
        if normaliser not in NORMALISERS:
            raise ValueError(f"normaliser: must be one of {NORMALISERS}, got {normaliser!r}")
        if normaliser == "shared" and mode != "normalized":
            raise ValueError(f"normaliser: 'shared' applies to mode 'normalized' only, got mode {mode!r}")
        self.normaliser = normaliser
        self._printed = mode == "normalized" and normaliser == "own"
        self.gamma = ck.scalar(gamma, "gamma", "1/m²", lt=0.0)
        self.balance_rule = check_rule(balance_rule, "balance_rule")
        self.ageing_tau = (
            None
            if ageing_tau is None
            else ck.scalar(ageing_tau, "ageing_tau", "s, the ageing time constant", gt=0.0)
        )
        if name is None:
            name = (
                "ppum"
                + ("" if mode == "normalized" else "-" + mode)
                + ("-shared" if normaliser == "shared" else "")
                + ("-ageing" if ageing_tau else "")
                + ("-mean-balance" if balance_rule == "mean" else "")
            )
        super().__init__(olm, mode, rho_c, name, working_memory)

    def _reset_extra(self) -> None:
        self.ev_w = np.full(self.grid.shape, 0.75)
        self.ev_mass = np.zeros(self.grid.shape)  # p̂_s of eq. 14 per cell (the printed reading only)
        self._nz_buf = np.empty(self.grid.shape[0] * self.grid.shape[1], np.int64)
        self._refresh()
        self._flat: tuple[NDArray, ...] = ()

    def _flat_maps(self) -> tuple[NDArray, ...]:
        """The per-cell evidence maps (in_view, seen, ev_counts, ev_t, ev_w, ev_mass) as flat views,
        the same objects every step (the C loops look their addresses up once); rebuilt when they
        are no longer views of the maps (a copied memory: ``copy.deepcopy`` copies views apart)."""
        maps = (self.in_view, self.seen, self.ev_counts, self.ev_t, self.ev_w, self.ev_mass)
        flat = self._flat
        if len(flat) != len(maps) or any(f.base is not m for f, m in zip(flat, maps, strict=True)):
            flat = self._flat = tuple(m.reshape(-1) for m in maps)
        return flat

    def _store(self, t: float, warm_up: int) -> None:
        kern = _kernels.kernels()
        if kern is None:
            self._store_numpy(t, warm_up)
            return
        # _Observing._store + _store_extra + _refresh in one compiled pass over the cells
        w = float(source_weight(self.wm.mean_variance, self.gamma))
        in_view, seen, ev_counts, ev_t, ev_w, ev_mass = self._flat_maps()
        fov = np.ascontiguousarray(self.wm.fov).reshape(-1)
        counts = np.ascontiguousarray(self.wm.counts, dtype=float).reshape(-1)
        n = kern.store(
            fov,
            in_view,
            int(warm_up),
            seen,
            ev_counts,
            counts,
            ev_t,
            float(t),
            ev_w,
            w,
            self._wf_seen,
            self._unseen_f,
            self._nz_buf,
        )
        self._nz = self._nz_buf[:n].copy()
        self._update_unseen()  # the never-seen cells' indices (the estimate reads the OLM there)
        if self._printed:  # the cells the kernel just stored: in view for warm_up scans in a row
            mass = getattr(kern, "store_mass", None)  # the C loops have it, numba's not
            if mass is not None:
                mass(fov, in_view, warm_up, counts, self.wm.grid_total, ev_mass)
            else:
                self._store_mass(self.wm.fov & (self.in_view >= warm_up))
        self.t = t

    def _store_numpy(self, t: float, warm_up: int) -> None:
        """_Observing._store + _store_extra (the same arrays), with the full-view case (every cell
        stored: a static sensor that sees the map) as fills instead of masked copies."""
        v = self.wm.fov
        self.in_view += 1
        self.in_view *= v
        f = v & (self.in_view >= warm_up) if warm_up > 1 else v
        if self._printed:
            self._store_mass(f)
        if not f.all():
            self.seen |= f
            np.copyto(self.ev_counts, self.wm.counts, where=f)
            np.copyto(self.ev_t, t, where=f)
            self._store_extra(f, t)
        else:
            if self._n_seen != self.seen.size:  # else every cell is seen already
                self.seen.fill(True)
                self._unseen_f.fill(0.0)
            np.copyto(self.ev_counts, self.wm.counts)
            self.ev_t.fill(t)
            w = float(source_weight(self.wm.mean_variance, self.gamma))
            self.ev_w.fill(w)
            self._wf_seen.fill(1.0 - w)
            self._nz = np.flatnonzero(self.ev_counts.reshape(-1) > 0.0)
        self._update_unseen()
        self.t = t

    def _store_mass(self, f: NDArray[np.bool_]) -> None:
        """Store eq. 14's p̂_s = c_WM / Σ_M c_WM of this scan on the cells ``f`` (0 if nobody is tracked)."""
        np.copyto(self.ev_mass, self.wm.probability(), where=f)

    def _update_unseen(self) -> None:
        # flat indices of the never-seen cells, recomputed only when the seen area grew
        n_seen = int(np.count_nonzero(self.seen))
        if n_seen != self._n_seen:
            self._n_seen = n_seen
            self._unseen = np.flatnonzero(~self.seen.reshape(-1))

    def _store_extra(self, f, t) -> None:
        w = source_weight(self.wm.mean_variance, self.gamma)
        np.copyto(self.ev_w, w, where=f)
        # _refresh's arrays change only on the cells just stored (now seen, weight w): update them
        # there (the same values: (1 − w)·1 and 0), and the non-empty evidence cells everywhere
        ff = f.reshape(-1)
        np.copyto(self._wf_seen, 1.0 - self.ev_w.reshape(-1), where=ff)
        np.copyto(self._unseen_f, 0.0, where=ff)
        self._nz = np.flatnonzero(self.ev_counts.reshape(-1) > 0.0)

    def _refresh(self) -> None:
        # Kept between observations so that estimate() does not recompute them: the cells whose
        # evidence holds people (elsewhere in the seen area m_s = 0 and eq. 26 + 30 give exactly 0),
        # the OLM's eq. 25 weight over the seen cells, and the mask of never-seen cells.
        s = self.seen.ravel()
        self._nz = np.flatnonzero(self.ev_counts.ravel() > 0.0)
        self._wf_seen = (1.0 - self.ev_w.ravel()) * s
        self._unseen_f = (~s).astype(float)
        self._n_seen = -1
        self._update_unseen()

    def estimate(self, t: float) -> DensityMap:
        """Fused mass of "crowded" at ``t`` (s); cells never seen hold the OLM's mass."""
        t = ck.scalar(t, "t", "s")
        s = self.seen.ravel()
        if not s.any():
            return DensityMap(self.grid, self._bpa_from_counts(self.olm.counts(t)), t)
        nz = self._nz
        w = self.ev_w.ravel()[nz]
        if self._printed:
            return self._estimate_printed(t, s, nz, w)
        ev = self.ev_counts.ravel()[nz]
        compiled = self.ageing_tau is None and self.mode in ("normalized", "occupancy")
        # the occupancy BPA reads the OLM on the never-seen and the evidence cells only (_estimate_cells);
        # the shared normaliser needs Σ c_OLM and Σ w_f c_OLM over the grid (one compiled pass)
        kern = _kernels.kernels() if compiled and self.mode == "normalized" else None
        if kern is not None:
            return self._estimate_compiled(kern, t, self.olm.counts(t).ravel(), nz, ev, w)
        if compiled:
            return self._estimate_cells(t, nz, ev, w)
        c_f = self.olm.counts(t).ravel()
        if self.mode == "occupancy":
            c_c = self.rho_c * self.grid.cell_area  # ρ / (ρ + ρ_c) with ρ = c / area
            m_f = c_f / (c_f + c_c)
            ms_nz = ev / (ev + c_c)
            fused_nz = _fuse(ms_nz, m_f[nz], w, self.balance_rule)
        elif self.mode == "peak":
            c_peak = max(float(c_f.max()), float(ev.max()) if ev.size else 0.0)
            if c_peak <= 0:
                return DensityMap(self.grid, self.grid.zeros(), t)
            m_f = c_f * (1.0 / c_peak)
            ms_nz = ev * (1.0 / c_peak)
            fused_nz = _fuse(ms_nz, m_f[nz], w, self.balance_rule)
        else:
            n_ref = max(float(c_f.sum()), float(ev.sum()))
            if n_ref <= 0:
                return DensityMap(self.grid, self.grid.zeros(), t)
            m_f = c_f * (1.0 / n_ref)
            ms_nz = np.minimum(ev / n_ref, 1.0)
            fused_nz = _fuse(ms_nz, m_f[nz], w, self.balance_rule)
            target = float(np.dot(w, ms_nz) + np.dot(self._wf_seen, m_f))
            total = float(fused_nz.sum())
            if total > 0:
                fused_nz *= target / total
                np.minimum(fused_nz, 1.0, out=fused_nz)
        return self._compose(t, s, nz, m_f, fused_nz)

    def _compose(self, t: float, s: NDArray[np.bool_], nz, m_f: NDArray[np.float64], fused_nz) -> DensityMap:
        """The estimate from the OLM's masses ``m_f`` (flat, per cell) and the fused masses of the
        non-empty evidence cells ``nz``: m_f on never-seen cells, the fused mass on ``nz``, 0 on the rest
        of the seen area; with ageing, every seen cell relaxes to m_f as its evidence ages."""
        if self.ageing_tau is None:
            out = m_f * self._unseen_f
            out[nz] = fused_nz
        else:
            fused = np.zeros_like(m_f)
            fused[nz] = fused_nz
            age = np.maximum(t - np.where(s, self.ev_t.ravel(), t), 0.0)
            out = np.where(s, m_f + np.exp(-age / self.ageing_tau) * (fused - m_f), m_f)
        # a fresh array, finite and in [0, 1] by construction: no checks, no copy
        return DensityMap._trusted(self.grid, out.reshape(self.grid.shape), t)

    def _estimate_printed(self, t: float, s: NDArray[np.bool_], nz, w) -> DensityMap:
        """:meth:`estimate` of the printed ``normalized`` reading: eq. 14 per source, eq. 25–30, no more.

        m_f = c_OLM(t) / Σ_M c_OLM(t) everywhere (0 if the OLM predicts nobody); on the cells whose
        stored p̂_s is > 0 the fused mass of eq. 26 + 30; exactly 0 on the other seen cells (eq. 30
        with m_s = 0); m_f on never-seen cells. With ageing, seen cells relax to m_f.
        """
        uns = self._unseen
        if self.ageing_tau is None and 2 * (uns.size + nz.size) <= s.size:
            # the OLM only where the fusion reads it: the never-seen cells, the evidence cells, and
            # its total over M (OfflineMemory.total: in closed form where the model offers it)
            total = self.olm.total(t)
            c = self.olm.counts_at(t, np.concatenate([uns, nz]) if uns.size else nz)
            m = c / total if total > 0 else np.zeros_like(c)
            out = np.zeros(s.size)
            out[uns] = m[: uns.size]
            out[nz] = _fuse(self.ev_mass.ravel()[nz], m[uns.size :], w, self.balance_rule)
            return DensityMap._trusted(self.grid, out.reshape(self.grid.shape), t)
        c_f = self.olm.counts(t).ravel()
        total = float(c_f.sum())
        m_f = c_f / total if total > 0 else np.zeros_like(c_f)
        fused_nz = _fuse(self.ev_mass.ravel()[nz], m_f[nz], w, self.balance_rule)
        return self._compose(t, s, nz, m_f, fused_nz)

    def _estimate_cells(self, t: float, nz, ev, w) -> DensityMap:
        """:meth:`estimate` without ageing (normalised and occupancy BPA), on the cells that need it:
        the output is the OLM's mass on never-seen cells, the fused mass on the non-empty evidence
        cells and exactly 0 on the rest of the seen area. The occupancy BPA needs the OLM on those
        cells only; the normalised one also needs Σ c_OLM and Σ w_f c_OLM over the grid. The same
        numbers (Σ w_f m_f is taken as Σ w_f c_OLM / N here, not Σ w_f (c_OLM / N): last bits)."""
        uns = self._unseen
        out = np.zeros(self.grid.ny * self.grid.nx)
        if self.mode == "occupancy":
            c_c = self.rho_c * self.grid.cell_area
            c = self.olm.counts_at(t, np.concatenate([uns, nz]) if uns.size else nz)
            m = c / (c + c_c)
            out[uns] = m[: uns.size]
            fused_nz = _fuse(ev / (ev + c_c), m[uns.size :], w, self.balance_rule)
        else:
            c_f = self.olm.counts(t).ravel()
            n_ref = max(float(c_f.sum()), float(ev.sum()))
            if n_ref <= 0:
                return DensityMap(self.grid, self.grid.zeros(), t)
            inv = 1.0 / n_ref
            ms_nz = np.minimum(ev / n_ref, 1.0)
            fused_nz = _fuse(ms_nz, c_f[nz] * inv, w, self.balance_rule)
            target = float(np.dot(w, ms_nz) + np.dot(self._wf_seen, c_f) * inv)
            total = float(fused_nz.sum())
            if total > 0:
                fused_nz *= target / total
                np.minimum(fused_nz, 1.0, out=fused_nz)
            if uns.size:
                out[uns] = c_f[uns] * inv
        out[nz] = fused_nz
        return DensityMap._trusted(self.grid, out.reshape(self.grid.shape), t)

    def _estimate_compiled(self, kern, t: float, c_f, nz, ev, w) -> DensityMap:
        """:meth:`estimate` without ageing, its full-grid passes in one compiled loop: the same
        numbers (up to the last bits of the sum Σ w_f m_f, sequential here)."""
        out = np.empty(c_f.shape[0])
        if self.mode == "occupancy":
            c_c = self.rho_c * self.grid.cell_area
            kern.olm_mass(c_f, 1.0, c_c, True, self._wf_seen, self._unseen_f, out)
            cf_nz = c_f[nz]
            fused_nz = _fuse(ev / (ev + c_c), cf_nz / (cf_nz + c_c), w, self.balance_rule)
        else:
            n_ref = max(float(c_f.sum()), float(ev.sum()))
            if n_ref <= 0:
                return DensityMap(self.grid, self.grid.zeros(), t)
            inv = 1.0 / n_ref
            wf_mf = kern.olm_mass(c_f, inv, 0.0, False, self._wf_seen, self._unseen_f, out)
            ms_nz = np.minimum(ev / n_ref, 1.0)
            fused_nz = _fuse(ms_nz, c_f[nz] * inv, w, self.balance_rule)
            target = float(np.dot(w, ms_nz) + wf_mf)
            total = float(fused_nz.sum())
            if total > 0:
                fused_nz *= target / total
                np.minimum(fused_nz, 1.0, out=fused_nz)
        out[nz] = fused_nz
        return DensityMap._trusted(self.grid, out.reshape(self.grid.shape), t)


def _fuse(
    m_s: NDArray[np.float64], m_f: NDArray[np.float64], w_s: NDArray[np.float64], rule: str = "paper"
) -> NDArray[np.float64]:
    """:func:`memory.fusion.combine` without the input checks (inputs valid by construction)."""
    if rule == "paper":
        b = 2.0 * w_s * m_s
        b += (1.0 - 2.0 * w_s) * m_f
    else:
        b = (2.0 * w_s - 1.0) * m_s
        b += (2.0 - 2.0 * w_s) * m_f
    np.clip(b, 0.0, 1.0, out=b)  # balanced OLM mass m_f' (eq. 26)
    ab = m_s * b
    den = (1.0 - m_s) * (1.0 - b)
    den += ab
    if den.size == 0 or den.min() > 0.0:
        return np.divide(ab, den, out=ab) if den.size else ab
    return combine_unchecked(m_s, m_f, w_s, rule)  # total conflict somewhere: the careful path
