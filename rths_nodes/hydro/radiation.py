"""Radiation memory of Cummins' equation: the kernel K(t), its state-space realisation, and
the direct convolution.

    (M + A∞) ẍ + ∫₀ᵗ K(t − τ) ẋ(τ) dτ + C x = F_exc + F_visc + F_line

    K_ij(t) = (2/π) ∫₀^∞ B_ij(ω) cos(ωt) dω                  [N/m/s, N/s, N m/s per s]

`impulse_response` computes K on a time grid by the trapezoidal cosine transform of the BEM
damping (B(0) = 0 added at ω = 0; the BEM grid's top frequency truncates it).  `Ogilvie`
inverts it: A(ω) = A∞ − (1/ω) ∫₀^∞ K(t) sin(ωt) dt, B(ω) = ∫₀^∞ K(t) cos(ωt) dt, which the
tests use to check K and A∞ against the BEM's own A(ω), B(ω).

`fit_state_space` realises every significant K_ij (i, j) as a SISO system
ż = A z + B ẋ_j, F_ij = C z (K_ij(t) = C e^{At} B), from samples of K by the singular value
decomposition of their Hankel matrix (Kung's method, the approach of WEC-Sim's BEMIO
ss_fitting), the continuous A by the matrix logarithm of the discrete one (exact at the
samples).  The order of each pair is the lowest whose kernel error (RMS over the kernel's
length, normalised by the RMS of K_ij) is below `tolerance`, whose poles are stable and fast
enough for the body's RK4 at Δt_con; the assembled 6×6 realisation must be passive within
the same tolerance: the Hermitian part of K̂(ω) = C (iω − A)⁻¹ B, DOFs scaled by their peak
damping, has no eigenvalue below −tolerance on a dense grid (the cylinder at 1 %: −0.24 %,
where B(ω) ≈ 0 and the fit's error is all there is).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from .blas import single_threaded

RK4_STABLE = 2.5          # |λ| Δt below which RK4 is stable for every stable pole (2.78 on
#                           the real axis, 2.83 on the imaginary one)


def impulse_response(omega: np.ndarray, damping: np.ndarray, t: np.ndarray) -> np.ndarray:
    """K(t) (nt, 6, 6) from B(ω) (nω, 6, 6) on the grid ω [rad/s]: B taken as 0 at ω = 0 and
    beyond the grid's top, linearly interpolated onto a uniform grid of half the grid's
    smallest spacing (so gaps, e.g. irregular frequencies left out, do not alias), and the
    cosine transform by the trapezoidal rule."""
    omega = np.asarray(omega, dtype=float)
    if omega[0] > 0:
        omega = np.concatenate([[0.0], omega])
        damping = np.concatenate([np.zeros((1,) + damping.shape[1:]), damping])
    step = np.min(np.diff(omega)) / 2
    fine = np.linspace(0.0, omega[-1], int(np.ceil(omega[-1] / step)) + 1)
    flat = damping.reshape(len(omega), -1)
    b = np.stack([np.interp(fine, omega, flat[:, k]) for k in range(flat.shape[1])], axis=1)
    weights = np.full(len(fine), fine[1] - fine[0])
    weights[0] = weights[-1] = (fine[1] - fine[0]) / 2
    cos = np.cos(np.outer(t, fine)) * weights              # (nt, nω)
    return ((2.0 / np.pi) * (cos @ b)).reshape((len(t),) + damping.shape[1:])


def frequency_response(t: np.ndarray, kernel: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """K̂(ω) = ∫₀^T K(t) e^{−iωt} dt (nω, 6, 6) by the trapezoidal rule on t:
    Re K̂ = B(ω), Im K̂ = ω (A(ω) − A∞) (Ogilvie)."""
    w = np.full(len(t), t[1] - t[0])
    w[0] = w[-1] = (t[1] - t[0]) / 2
    e = np.exp(-1j * np.outer(omega, t)) * w
    return np.einsum('wt,tij->wij', e, kernel)


@dataclass(frozen=True)
class PairFit:
    """The realisation of one kernel entry K_ij."""

    i: int                  # influenced DOF
    j: int                  # radiating DOF (the velocity it takes)
    a: np.ndarray           # (r, r) [1/s]
    b: np.ndarray           # (r,)
    c: np.ndarray           # (r,)
    error: float            # normalised RMS kernel error [-]

    @property
    def order(self) -> int:
        return self.a.shape[0]


@dataclass(frozen=True)
class StateSpaceRadiation:
    """All pairs assembled: ż = A z + B ẋ, F_rad = C z (A block diagonal)."""

    a: np.ndarray           # (n, n)
    b: np.ndarray           # (n, 6)
    c: np.ndarray           # (6, n)
    pairs: tuple[PairFit, ...]
    tolerance: float

    @property
    def order(self) -> int:
        return self.a.shape[0]

    def per_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The realisation as a time-stepping kernel reads it, one row per state s:
        index[s] = (first, end) of the nonzero entries of A's row s (its modal block, or its
        pair's whole block for a dense realisation), the radiating DOF j and the influenced
        DOF i; gain[s] = (B[s, j], C[i, s]).  In the modal form the fit gives, about 275
        products per evaluation for the cylinder's order 69, against 5 600 for the dense A,
        B, C."""
        index = np.zeros((self.order, 4), dtype=np.int64)
        gain = np.zeros((self.order, 2))
        k = 0
        for p in self.pairs:
            for row in range(p.order):
                used = np.flatnonzero(p.a[row])
                first, end = (used[0], used[-1] + 1) if len(used) else (row, row)
                index[k + row] = (k + first, k + end, p.j, p.i)
            gain[k:k + p.order, 0], gain[k:k + p.order, 1] = p.b, p.c
            k += p.order
        return index, gain

    def kernel(self, t: np.ndarray) -> np.ndarray:
        """K(t) of the realisation (nt, 6, 6)."""
        out = np.zeros((len(t), 6, 6))
        for p in self.pairs:
            out[:, p.i, p.j] = pair_kernel(p.a, p.b, p.c, t)
        return out

    def transfer(self, omega: np.ndarray) -> np.ndarray:
        """K̂(ω) = C (iω I − A)⁻¹ B (nω, 6, 6)."""
        out = np.zeros((len(omega), 6, 6), dtype=complex)
        for p in self.pairs:
            eye = np.eye(p.order)
            for k, w in enumerate(omega):
                out[k, p.i, p.j] = p.c @ np.linalg.solve(1j * w * eye - p.a, p.b)
        return out

    def passivity_margin(self, omega: np.ndarray, scale: np.ndarray) -> float:
        """min over ω of the smallest eigenvalue of the Hermitian part of K̂(ω) with DOF i
        divided by √scale_i (scale: each DOF's peak radiation damping; ≥ 0: passive; a
        negative value is the energy the realisation could return, as a fraction of the
        DOF's peak damping)."""
        h = self.transfer(omega)
        herm = 0.5 * (h + np.conj(np.transpose(h, (0, 2, 1))))
        s = np.sqrt(np.where(scale > 0, scale, 1.0))
        return float(np.linalg.eigvalsh(herm / np.outer(s, s)).min())


def pair_kernel(a: np.ndarray, b: np.ndarray, c: np.ndarray, t: np.ndarray) -> np.ndarray:
    """K(t) = C e^{At} B of one SISO realisation on the grid t [s], by the eigenvectors of A."""
    lam, vec = np.linalg.eig(a)
    return np.real(np.exp(np.outer(t, lam)) @ ((c @ vec) * np.linalg.solve(vec, b)))


def _nrms(fit: np.ndarray, ref: np.ndarray) -> float:
    return float(np.sqrt(np.mean((fit - ref) ** 2)) / max(np.sqrt(np.mean(ref ** 2)), 1e-300))


def _kung(samples: np.ndarray, ts: float, max_order: int):
    """Continuous realisations of orders 1..max_order from samples K(k ts), k = 0..N−1,
    yielded as (a, b, c); orders whose discrete poles have no real logarithm are skipped."""
    half = len(samples) // 2
    hankel = scipy.linalg.hankel(samples[:half], samples[half - 1:2 * half - 1])
    u, s, vt = np.linalg.svd(hankel)
    for r in range(1, max_order + 1):
        sq = np.sqrt(s[:r])
        obs = u[:, :r] * sq
        ctrl = (vt[:r].T * sq).T
        ad = np.linalg.lstsq(obs[:-1], obs[1:], rcond=None)[0]
        lam = np.linalg.eigvals(ad)
        if np.any(np.abs(lam) >= 1.0) or np.any((np.abs(lam.imag) < 1e-12) & (lam.real <= 0)):
            continue                       # unstable, or no real matrix logarithm
        a = scipy.linalg.logm(ad) / ts
        if np.iscomplexobj(a):
            if np.abs(a.imag).max() > 1e-8 * np.abs(a).max():
                continue
            a = a.real
        yield a, ctrl[:, 0].copy(), obs[0].copy()


def _modal(pair: PairFit, t: np.ndarray, ref: np.ndarray) -> PairFit:
    """The same realisation in real modal form: A block diagonal in 1×1 blocks (real poles
    λ) and 2×2 blocks [[σ, ω], [−ω, σ]] (poles σ ± iω), B and C transformed with it, so a
    time step costs one or two products per state instead of the order's.  The kernel error
    is evaluated again on the transformed realisation (t, ref: the fitted samples)."""
    lam, vec = np.linalg.eig(pair.a)
    columns, blocks = [], []
    for k in np.argsort(-np.abs(lam.imag), kind='stable'):
        if lam[k].imag < -1e-12 * abs(lam[k]):
            continue                       # the conjugate's block covers it
        if lam[k].imag > 1e-12 * abs(lam[k]):
            columns += [vec[:, k].real, vec[:, k].imag]
            blocks.append(np.array([[lam[k].real, lam[k].imag], [-lam[k].imag, lam[k].real]]))
        else:
            columns.append(vec[:, k].real)
            blocks.append(np.array([[lam[k].real]]))
    basis = np.stack(columns, axis=1)
    a = scipy.linalg.block_diag(*blocks)
    b = np.linalg.solve(basis, pair.b)
    c = pair.c @ basis
    return PairFit(pair.i, pair.j, a, b, c, _nrms(pair_kernel(a, b, c, t), ref))


def significant_pairs(kernel: np.ndarray, threshold: float = 1e-3) -> list[tuple[int, int]]:
    """(i, j) whose peak |K_ij| exceeds threshold × √(peak K_ii · peak K_jj)."""
    peak = np.abs(kernel).max(axis=0)
    diag = np.diag(peak)
    return [(i, j) for i in range(6) for j in range(6)
            if diag[i] > 0 and diag[j] > 0
            and peak[i, j] > threshold * np.sqrt(diag[i] * diag[j])
            and peak[i, j] > threshold * diag.max()]


def fit_state_space(omega: np.ndarray, damping: np.ndarray, *, tolerance: float = 0.01,
                    max_order: int = 12, t_end: float = 10.0, ts: float = 0.05,
                    dt: float = 0.002) -> StateSpaceRadiation:
    """Realise K(t) from B(ω) pair by pair (see the module doc).

    tolerance: the normalised RMS kernel error each pair must reach [-]; max_order: the
    largest order tried per pair; t_end, ts: length and sampling of the fitted kernel [s];
    dt: the integrator's step [s] (poles with |λ| dt > RK4_STABLE are refused).
    Raises ValueError if a pair cannot be fitted or the realisation is not passive.
    """
    with single_threaded():
        return _fit(omega, damping, tolerance, max_order, t_end, ts, dt)


def _fit(omega, damping, tolerance, max_order, t_end, ts, dt) -> StateSpaceRadiation:
    t = np.arange(int(round(t_end / ts)) + 1) * ts
    kernel = impulse_response(omega, damping, t)
    pairs = []
    for i, j in significant_pairs(kernel):
        ref = kernel[:, i, j]
        best = None
        for a, b, c in _kung(ref, ts, max_order):
            lam = np.linalg.eigvals(a)
            if np.any(lam.real >= 0) or np.abs(lam).max() * dt > RK4_STABLE:
                continue
            err = _nrms(pair_kernel(a, b, c, t), ref)
            if best is None or err < best.error:
                best = PairFit(i, j, a, b, c, err)
            if err < tolerance:
                break
        if best is None or best.error >= tolerance:
            got = 'no stable realisation' if best is None else f'{best.error:.3g}'
            raise ValueError(f'radiation kernel K[{i},{j}]: no realisation up to order '
                             f'{max_order} reaches the error {tolerance} (best {got})')
        modal = _modal(best, t, ref)
        pairs.append(modal if modal.error < tolerance else best)   # ill-conditioned: dense
    n = sum(p.order for p in pairs)
    a = np.zeros((n, n))
    b = np.zeros((n, 6))
    c = np.zeros((6, n))
    k = 0
    for p in pairs:
        s = slice(k, k + p.order)
        a[s, s] = p.a
        b[s, p.j] = p.b
        c[p.i, s] = p.c
        k += p.order
    ss = StateSpaceRadiation(a, b, c, tuple(pairs), tolerance)
    margin = ss.passivity_margin(np.linspace(0.01, float(np.max(omega)), 400),
                                 np.abs(damping).max(axis=0).diagonal())
    if margin < -tolerance:
        raise ValueError(f'radiation state space is not passive within its tolerance: the '
                         f'Hermitian part of K(w) reaches {margin:.3g} of a DOF\'s peak damping')
    return ss


@dataclass(frozen=True)
class ConvolutionKernel:
    """K tabulated for the body's direct convolution: values[c, p, lag] =
    K_{i_p j_p}((lag + c/2) Δt) for the stage offsets c = 0, 1, 2 (start, middle, end of the
    step) and lag = 0 .. L, L = t_end/Δt steps of velocity history."""

    values: np.ndarray       # (3, npairs, L + 1)
    i: np.ndarray            # (npairs,) influenced DOF
    j: np.ndarray            # (npairs,) radiating DOF
    length: int              # L [steps]
    dt: float                # [s]


def convolution_kernel(omega: np.ndarray, damping: np.ndarray, dt: float,
                       t_end: float = 10.0) -> ConvolutionKernel:
    """The kernel for the body's convolution, truncated at t_end [s]."""
    length = int(round(t_end / dt))
    t = np.arange(2 * length + 3) * (dt / 2)
    kernel = impulse_response(omega, damping, t)
    pairs = significant_pairs(kernel)
    lags = 2 * np.arange(length + 1)
    values = np.stack([np.stack([kernel[lags + c, i, j] for i, j in pairs]) for c in range(3)])
    return ConvolutionKernel(np.ascontiguousarray(values),
                             np.array([p[0] for p in pairs], dtype=np.int64),
                             np.array([p[1] for p in pairs], dtype=np.int64), length, dt)
