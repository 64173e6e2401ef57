"""CasADi-family internal: the eigen-clip of ``casadi-sqp``'s Lagrangian Hessian as compiled C.

Used only by :mod:`solvers.casadi.nlp` (compiled form, option ``convexify="clip"``, the default).

:func:`clip_source` writes the C of one ``casadi.external`` function ``name(x, ps, G, lam_f,
lam_g) -> H`` (dense ``(nx, nx)``) that calls the CasADi-generated upper-triangle Hessian ``inner``
(in the same file), mirrors it to the full symmetric matrix (exactly as ``U + Uᵀ − diag U``) and
makes it positive definite in place, the same rule as the numpy callback
(:class:`solvers.casadi.nlp._EigenClip`, the ``"callback"`` variant): if ``H − floor·I`` has a
Cholesky factor, ``H`` is returned unchanged (bit for bit the callback's answer); otherwise
``V max(Λ, floor) Vᵀ`` from LAPACK's ``dsyevd`` and ``cblas_dgemm`` in numpy's own library, called
as numpy calls them, so the clipped matrices equal the callback's bit for bit (a hand-written Jacobi
decomposition, tried first, agreed only to round-off and changed one plan's path). Where numpy's
LAPACK is not a library this can link (:func:`numpy_lapack` finds none), the callback runs and
``backend_form`` says why. No Python runs inside ``sqpmethod``'s iterations. A non-finite Hessian
makes the evaluation fail (CasADi then reports it as the callback's exception would).
"""

from __future__ import annotations

import ctypes
import os
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

__all__ = ["NumpyLapack", "clip_source", "numpy_lapack"]

_TEMPLATE = r"""
/* ---- eigen-clip wrapper (rho-bench, solvers/casadi/hessian_clip.py) ---- */
/* numpy's own LAPACK / BLAS ({lib}), called as numpy calls them */
typedef long long rc_int;
extern void {pre}dpotrf{suf}(const char* uplo, const rc_int* n, double* a, const rc_int* lda, rc_int* info);
extern void {pre}dsyevd{suf}(const char* jobz, const char* uplo, const rc_int* n, double* a,
                          const rc_int* lda, double* w, double* work, const rc_int* lwork,
                          rc_int* iwork, const rc_int* liwork, rc_int* info);
extern void {pre}cblas_dgemm{csuf}(int order, int transa, int transb, rc_int m, rc_int n, rc_int k,
                              double alpha, const double* a, rc_int lda, const double* b,
                              rc_int ldb, double beta, double* c, rc_int ldc);
#define RC_NX {nx}
#define RC_NNZ {nnz}
#define RC_FLOOR {floor}
#define RC_INNER_W {inner_w}
#define RC_LWORK (1 + 6 * RC_NX + 2 * RC_NX * RC_NX)
#define RC_LIWORK (3 + 5 * RC_NX)

CASADI_SYMBOL_EXPORT int {name}(const casadi_real** arg, casadi_real** res, casadi_int* iw,
                                casadi_real* w, int mem) {{
  casadi_real* U = w + RC_INNER_W;     /* the triangle's nonzeros */
  casadi_real* D = U + RC_NNZ;         /* the triangle, dense */
  casadi_real* A = D + RC_NX * RC_NX;  /* LAPACK's matrix (column-major) */
  casadi_real* V = A + RC_NX * RC_NX;  /* eigenvectors, row-major (numpy's V) */
  casadi_real* ev = V + RC_NX * RC_NX;
  casadi_real* work = ev + RC_NX;
  rc_int* iwork = (rc_int*) iw + {inner_iw};
  casadi_real* H = res[0];
  casadi_real* inner_res[1];
  const casadi_int* sp = {inner}_sparsity_out(0);
  rc_int n = RC_NX, info = 0, lwork = -1, liwork = -1, iq;
  casadi_real q;
  casadi_int i, j, k;
  if (H == 0) return 0;
  inner_res[0] = U;
  if ({inner}(arg, inner_res, iw, w, 0)) return 1;
  for (i = 0; i < RC_NX * RC_NX; ++i) D[i] = 0.0;
  if (sp[2] == 1) {{ /* dense (column-major) */
    for (i = 0; i < RC_NX * RC_NX; ++i) D[i] = U[i];
  }} else {{ /* compressed columns */
    const casadi_int* colind = sp + 2;
    const casadi_int* row = sp + 2 + RC_NX + 1;
    for (j = 0; j < RC_NX; ++j)
      for (k = colind[j]; k < colind[j + 1]; ++k) D[row[k] + j * RC_NX] = U[k];
  }}
  /* H = (U + U') - diag(diag U), as the MX graph of the numpy-callback form computes it */
  for (i = 0; i < RC_NX; ++i)
    for (j = 0; j < RC_NX; ++j) {{
      casadi_real h = D[i + j * RC_NX] + D[j + i * RC_NX];
      if (i == j) h = h - D[i + i * RC_NX];
      H[i + j * RC_NX] = h;
    }}
  /* np.linalg.cholesky(H - floor * eye): positive definite enough, keep H */
  for (i = 0; i < RC_NX; ++i)
    for (j = 0; j < RC_NX; ++j) A[i + j * RC_NX] = H[i + j * RC_NX] - (i == j ? RC_FLOOR : 0.0);
  {pre}dpotrf{suf}("L", &n, A, &n, &info);
  if (info == 0) return 0;
  /* w, V = np.linalg.eigh(0.5 * (H + H.T)); out = (V * clip(w, floor, inf)) @ V.T */
  for (i = 0; i < RC_NX; ++i)
    for (j = 0; j < RC_NX; ++j) A[i + j * RC_NX] = 0.5 * (H[i + j * RC_NX] + H[j + i * RC_NX]);
  {pre}dsyevd{suf}("V", "L", &n, A, &n, ev, &q, &lwork, &iq, &liwork, &info);
  if (info != 0 || (rc_int) q > RC_LWORK || iq > RC_LIWORK) return 1;
  lwork = (rc_int) q;
  liwork = iq;
  {pre}dsyevd{suf}("V", "L", &n, A, &n, ev, work, &lwork, iwork, &liwork, &info);
  if (info != 0) return 1;
  for (i = 0; i < RC_NX; ++i)
    for (k = 0; k < RC_NX; ++k) V[i * RC_NX + k] = A[i + k * RC_NX];
  for (k = 0; k < RC_NX; ++k) if (ev[k] < RC_FLOOR) ev[k] = RC_FLOOR;
  for (i = 0; i < RC_NX; ++i)
    for (k = 0; k < RC_NX; ++k) D[i * RC_NX + k] = V[i * RC_NX + k] * ev[k];
  /* row-major D (n, n) times V.T: numpy's matmul call (CblasRowMajor, NoTrans, Trans); the
     product is written row-major, and CasADi reads H column-major: the result is symmetric up to
     round-off, so it is transposed back explicitly */
  {pre}cblas_dgemm{csuf}(101, 111, 112, n, n, n, 1.0, D, n, V, n, 0.0, A, n);
  for (i = 0; i < RC_NX; ++i)
    for (j = 0; j < RC_NX; ++j) H[i + j * RC_NX] = A[i * RC_NX + j];
  return 0;
}}

CASADI_SYMBOL_EXPORT int {name}_checkout(void) {{ return 0; }}
CASADI_SYMBOL_EXPORT void {name}_release(int mem) {{ }}
CASADI_SYMBOL_EXPORT void {name}_incref(void) {{ }}
CASADI_SYMBOL_EXPORT void {name}_decref(void) {{ }}
CASADI_SYMBOL_EXPORT casadi_int {name}_n_in(void) {{ return {inner}_n_in(); }}
CASADI_SYMBOL_EXPORT casadi_int {name}_n_out(void) {{ return 1; }}
CASADI_SYMBOL_EXPORT casadi_real {name}_default_in(casadi_int i) {{ return {inner}_default_in(i); }}
CASADI_SYMBOL_EXPORT const char* {name}_name_in(casadi_int i) {{ return {inner}_name_in(i); }}
CASADI_SYMBOL_EXPORT const char* {name}_name_out(casadi_int i) {{ return i == 0 ? "H" : 0; }}
static const casadi_int rc_dense_sp[3] = {{RC_NX, RC_NX, 1}};
CASADI_SYMBOL_EXPORT const casadi_int* {name}_sparsity_in(casadi_int i) {{ return {inner}_sparsity_in(i); }}
CASADI_SYMBOL_EXPORT const casadi_int* {name}_sparsity_out(casadi_int i) {{
  return i == 0 ? rc_dense_sp : 0;
}}
CASADI_SYMBOL_EXPORT int {name}_work(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw,
                                     casadi_int* sz_w) {{
  {inner}_work(sz_arg, sz_res, sz_iw, sz_w);
  if (*sz_res < 1) *sz_res = 1;
  *sz_iw = {inner_iw} + RC_LIWORK;
  *sz_w = RC_INNER_W + RC_NNZ + 3 * RC_NX * RC_NX + RC_NX + RC_LWORK;
  return 0;
}}
"""


@dataclass(frozen=True)
class NumpyLapack:
    """numpy's own LAPACK / BLAS library and its symbol names (see :func:`numpy_lapack`)."""

    path: str
    prefix: str
    suffix: str  # of LAPACK symbols (``dsyevd`` → ``{prefix}dsyevd{suffix}``)
    cblas_suffix: str

    def link_args(self) -> tuple[str, ...]:
        """Linker arguments of a library that calls it (the same file numpy loaded)."""
        return (self.path, f"-Wl,-rpath,{os.path.dirname(self.path)}")


def numpy_lapack() -> tuple[NumpyLapack | None, str]:
    """The LAPACK library numpy's ``linalg`` calls, or None and why not.

    Known: the ``scipy-openblas`` wheels (64-bit integers, symbols ``scipy_dsyevd_64_``,
    ``scipy_cblas_dgemm64_``), found in ``numpy.libs`` beside the package. Any other build
    (e.g. a system OpenBLAS or MKL) gives None: then the numpy callback runs (bit-identical
    results need the very library numpy uses).
    """
    try:
        blas = np.show_config(mode="dicts")["Build Dependencies"]["lapack"]
    except Exception as exc:  # noqa: BLE001 - numpy without build information
        return None, f"numpy's LAPACK is unknown ({type(exc).__name__})"
    name, config = str(blas.get("name", "")), str(blas.get("openblas configuration", ""))
    if name != "scipy-openblas" or "USE64BITINT" not in config:
        return None, f"numpy's LAPACK is {name or 'unknown'!r}, not the 64-bit scipy-openblas"
    libs = Path(np.__file__).resolve().parent.parent / "numpy.libs"
    found = sorted(libs.glob("libscipy_openblas64_*.so*"))
    if len(found) != 1:
        return None, f"numpy's LAPACK library not found in {libs}"
    lib = NumpyLapack(str(found[0]), "scipy_", "_64_", "64_")
    try:
        handle = ctypes.CDLL(lib.path)
        for sym in (
            f"{lib.prefix}dpotrf{lib.suffix}",
            f"{lib.prefix}dsyevd{lib.suffix}",
            f"{lib.prefix}cblas_dgemm{lib.cblas_suffix}",
        ):
            getattr(handle, sym)
    except (OSError, AttributeError) as exc:
        return None, f"numpy's LAPACK library {lib.path} lacks a symbol ({exc})"
    return lib, ""


def clip_source(inner: ca.Function, name: str, floor: float, lapack: NumpyLapack) -> str:
    """C of the external ``name`` (same inputs as ``inner``, output the clipped dense Hessian).

    Parameters
    ----------
    inner : casadi.Function
        The upper triangle of the Lagrangian Hessian, ``(nx, nx)`` (SX; its generated C must be in
        the same file, before this code). One output; ``sz_res`` must be 1.
    name : str
        Exported function name.
    floor : float
        Eigenvalue floor (> 0) of the clip.
    lapack : NumpyLapack
        numpy's LAPACK (:func:`numpy_lapack`); the library must be linked with its
        :meth:`NumpyLapack.link_args`.
    """
    nx = inner.size1_out(0)
    if inner.n_out() != 1 or inner.size2_out(0) != nx or inner.sz_res() > 1:
        raise ValueError(f"inner: expected one square output and sz_res 1, got {inner}")
    return _TEMPLATE.format(
        nx=nx,
        nnz=inner.nnz_out(0),
        floor=f"{float(floor):.17g}",
        inner_w=inner.sz_w(),
        inner_iw=inner.sz_iw(),
        lib=os.path.basename(lapack.path),
        pre=lapack.prefix,
        suf=lapack.suffix,
        csuf=lapack.cblas_suffix,
        inner=inner.name(),
        name=name,
    )
