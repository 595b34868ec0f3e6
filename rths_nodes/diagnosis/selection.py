"""Fit the augmented model and select mechanisms: the diagnosis pipeline.

    1. Noise floor per recording and output (`locate.noise_floor`).
    2. Baseline: the nominal model, with the nominal parameters listed under `calibrate`
       re-estimated on the estimation data (a parameter error is not missing physics;
       `calibrate`, with restarts).  One the fit pushes to the edge of its range is held at
       the model file's value (it stands in for missing physics) until a term is accepted
       with which it stays inside (`_release_held`).
    3. Locate the baseline residual (time, frequency, regime; `locate`).
    4. Forward selection: every library mechanism the family can represent is fitted on top of
       the current model (bounded least squares on the residual normalised by the noise floor,
       all earlier terms and the calibrated nominal re-fitted with it; screened with the
       nominal held where the calibration left it and, when the calibration moved a parameter
       by more than ABSORBED_MOVE (or 10 %), also with those parameters where the model file
       gives them, since a distorted calibration can hide the term it absorbed; the
       JOINT_REFITS best of each screen by ΔBIC, and the one that lowered the cost most, are
       re-fitted with the nominal free: `_refitted`).  The best by
       the Bayesian information criterion with the effective sample count,
           ΔBIC = Σ_s n_eff,s·ln(RSS_s,before / RSS_s,after) − k·ln Σ_s n_eff,s,
       n_eff,s = n_s / τ_int,s per series s (dataset, output): a series whose floor is
       correlated counts for fewer independent samples without discounting the others,
       is accepted only if ΔBIC > BIC_THRESHOLD on the estimation data AND the held-out data
       improve significantly (one-sided sign-flip permutation test on the signed ranks of the
       per-block mean-square residual differences, `held_out_test`, p < HELD_OUT_ALPHA).
       Among the terms worth ΔBIC > BIC_THRESHOLD, one whose fitted parameter sits at a
       bound of its range (a surrogate for what it does not describe) is taken only when no
       term inside its range is.  Repeat while a term is accepted.
    5. Backward elimination (`_prune`): once no further term is accepted, every accepted term
       is removed in turn with the rest re-fitted; a term that is no longer worth
       ΔBIC > BIC_THRESHOLD (it stood in for terms found later) is dropped and reported under
       `pruned`.
    6. Candidates the data cannot tell from the accepted one (ΔBIC within BIC_THRESHOLD, or a
       contribution correlated > 0.9 with it and at least half its ΔBIC) are reported as
       confusable_with, with the experiment that would separate them.
"""
from __future__ import annotations

import logging
import math
import os
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
from scipy import stats
from scipy.optimize import least_squares

from rths_nodes.diagnosis import calibration, locate, verdict as verdicts
from rths_nodes.diagnosis.families import Dataset, ModelFamily
from rths_nodes.diagnosis.mechanisms import LIBRARY, separating_experiment
from rths_nodes.small_linalg import one_blas_thread

logger = logging.getLogger(__name__)

BIC_THRESHOLD = 10.0     # "very strong" evidence on the Kass–Raftery scale
HELD_OUT_ALPHA = 0.01    # one-sided level of the held-out test
MAX_TERMS = 4
MIN_BLOCKS = 10         # per held-out series
MAX_BLOCKS = 20         # per held-out series
FLIPS = 20000           # random sign assignments of the held-out test
JOINT_REFITS = 2        # screened candidates re-fitted with the nominal parameters free
COST_REFIT = 0.5        # ... and the one lowering the cost most, below this share of it
FIT_NFEV = 60           # model evaluations of a least-squares fit
SCREEN_NFEV = 24        # ... of a screening fit (nominal held): enough to rank candidates
ABSORBED_MOVE = 0.3     # a calibration that moved a parameter this much may hide a mechanism
# candidates are screened from the model file's values of the parameters the calibration
# moved by more than each of these, too: a Coulomb level 26 % up took part of a Maxwell arm's
# force (the arm, screened with it held there, lost to the baseline), while with b moved 89 %
# and τ_c 12 % a stiffness hardening showed only with b put back alone
GIVEN_MOVES = (ABSORBED_MOVE, 0.1)
CALIBRATION_RESTARTS = 2
PROFILE_SPAN = math.log(1.35)   # a freed parameter is profiled over ×/÷ 1.35 of its value ...
PROFILE_POINTS = 13             # ... at this many points (5 % apart)
PROFILE_EVALS = 30              # pattern-search evaluations of the term's parameters per point
PROFILED = 2                    # the best candidate's fits profiled, the better first ...
PROFILE_WORSE = 5.0             # ... but for one costing more than this times the best


@dataclass
class Split:
    """Estimation and validation datasets and the noise floor of every (dataset, output)."""

    estimation: list[Dataset]
    validation: list[Dataset]
    sigma: dict = field(default_factory=dict)
    tau: dict = field(default_factory=dict)
    floor_method: dict = field(default_factory=dict)
    periodic: dict = field(default_factory=dict)
    floors: dict = field(default_factory=dict)          # (dataset, output) → NoiseFloor
    nominal_specs: list = field(default_factory=list)   # re-estimated nominal parameters
    held: dict = field(default_factory=dict)            # name → value the fit pushed it to
    whole: dict = field(default_factory=dict)           # dataset name → uncut recording
    # (estimation dataset, output) → weight of each sample where its quantised reading dwells
    # on one count (locate.dwell_weights): the estimation cost's error model there
    dwell: dict = field(default_factory=dict)
    # what `fit` computed on these estimation data, by its exact inputs (`_memo_key`): a
    # fit's starts, least-squares runs and pattern searches, repeated when a candidate is
    # re-fitted for each screen that found it, are looked up, not run again
    memo: dict = field(default_factory=dict, repr=False)


@dataclass
class Fit:
    nominal: dict
    mechanisms: dict
    cost: float             # sum of squared normalised residuals on the estimation data
    n: int
    nfev: int = 0
    # the other local optima the fit's paths ended in, best first: each one more start of a
    # later fit (a non-smooth term's screen optimum at the wrong nominal need not be the
    # start from which the joint fit finds the plant's)
    alternatives: tuple = ()
    # nominal parameters not re-estimated before (the data without the term left them
    # undetermined) that this fit re-estimated, the term in place determining them (`_profile`)
    freed: tuple = ()


def split_data(family: ModelFamily, data: list[Dataset], validate: list[Dataset] | None
               ) -> Split:
    """Hold out the validation data: --validate files, else the last file, else the last third
    of the single file (cut at a whole period when the excitation is periodic).  The noise
    floor is estimated on each whole recording, before it is cut."""
    parent = {}
    if validate:
        est, val = list(data), list(validate)
    elif len(data) >= 2:
        est, val = list(data[:-1]), [data[-1]]
    else:
        ds = data[0]
        per = periodicity(ds)
        n = len(ds)
        cut = int(round(2 * n / 3))
        if per is not None and per.periods >= 3:
            cut = per.start + (per.periods - max(1, per.periods // 3)) * per.length
        est, val = [ds.slice(0, cut, '[estimation]')], [ds.slice(cut, n, '[validation]')]
        parent = {est[0].name: ds, val[0].name: ds}
    split = Split(est, val)
    floors = {}
    for ds in est + val:
        whole = parent.get(ds.name, ds)
        split.whole[ds.name] = whole
        split.periodic[ds.name] = periodicity(ds)
        if whole.name not in floors:
            floors[whole.name] = _floors(whole)
        for out in ds.measured:
            floor = floors[whole.name][out]
            split.floors[(ds.name, out)] = floor
            split.sigma[(ds.name, out)] = floor.sigma
            split.floor_method[(ds.name, out)] = floor.method
            split.tau[(ds.name, out)] = floor.tau
    for ds in est:
        for out, y in ds.measured.items():
            weights = locate.dwell_weights(y) if locate.quantisation_step(y) > 0 else None
            if weights is not None and np.any(weights < 1.0):
                split.dwell[(ds.name, out)] = weights
    return split


def _floors(ds: Dataset) -> dict:
    """{output: NoiseFloor} of one whole recording."""
    u = ds.inputs[_input_key(ds)]
    per = periodicity(ds)
    out = {}
    for name, y in ds.measured.items():
        if name == 'force' and 'force_raw' in ds.inputs and 'sos' in ds.inputs:
            out[name] = _inverse_dynamics_floor(ds)
        else:
            out[name] = locate.estimate_floor(y, per, u)
    return out


def _inverse_dynamics_floor(ds: Dataset) -> locate.NoiseFloor:
    """Inverse dynamics: the compared force is gain·u through the zero-phase derivative filter;
    its floor is the white noise of gain·u (smooth fit, and the spectrum above the dynamics;
    a recorded external force is input, not noise) through that filter."""
    from scipy.signal import sosfiltfilt
    raw = ds.inputs['force_raw']
    if 'external_force' in ds.inputs:
        raw = raw - ds.inputs['external_force']
    imp = np.zeros(401)
    imp[200] = 1.0
    h = sosfiltfilt(ds.inputs['sos'], imp)
    gain = float(np.sqrt(np.sum(h ** 2)))
    acf = np.correlate(h, h, 'full')
    acf = acf / acf.max()
    centre = acf.size // 2
    tau = float(max(1.0, acf.sum()))          # (Σh)²/Σh² of the filtered white noise
    smooth = locate.smooth_fit_floor(raw) * gain
    spectral, _ = locate.spectral_floor(raw)
    method = 'smooth fit of the force input (Savitzky–Golay), through the derivative filter'
    estimates = {method: smooth,
                 'spectrum of the force input above the dynamics, through the derivative '
                 'filter': spectral * gain}
    floor = locate.NoiseFloor(max(smooth, 1e-300), method, tau, raw.size / tau, estimates,
                              acf[centre:centre + locate.ACF_LAGS + 1])
    return locate.with_warning(floor)


def _input_key(ds: Dataset) -> str:
    return 'tau_in' if 'tau_in' in ds.inputs else 'u'


def periodicity(ds: Dataset) -> locate.Periodicity | None:
    """The periodic stretch of a recording's excitation over which a moving carriage (its
    measured z) repeats too (locate.repeating_part)."""
    per = locate.detect_period(ds.inputs[_input_key(ds)])
    return locate.repeating_part(per, [ds.inputs['z']]) if _moving(ds) else per


def _moving(ds: Dataset) -> bool:
    """True when the recording has a measured input besides the excitation that moves (a
    moving carriage's z): its sensor noise enters the prediction."""
    z = ds.inputs.get('z')
    return z is not None and (ds.info['moving_carriage'] if 'moving_carriage' in ds.info
                              else bool(np.ptp(z) > 0.0))


THREADS = max(1, min(4, os.cpu_count() or 1))     # per pool: one per core, at most 4
_POOL = ThreadPoolExecutor(max_workers=THREADS)
# the finite-difference columns of a fit's Jacobian, in threads of their own (a column's
# datasets go to _POOL: one pool waiting on itself could deadlock); the same evaluations as
# one after the other, so the same fit, bit for bit
_COLUMNS = ThreadPoolExecutor(max_workers=THREADS)


def predictions(family, datasets, nominal, mechanisms) -> list:
    """family.predict of every dataset, in threads (the families' kernels release the GIL):
    on 2 cores two datasets cost the wall time of one."""
    if len(datasets) < 2:
        return [family.predict(ds, nominal, mechanisms) for ds in datasets]
    return list(_POOL.map(lambda ds: family.predict(ds, nominal, mechanisms), datasets))


def normalised_residuals(family, datasets, split, nominal, mechanisms, dwell: bool = True
                         ) -> dict:
    """{(dataset, output): (measured − model)/σ} for every dataset and output.

    Where an estimation series' quantised reading dwells on one count (`split.dwell`), its
    quantisation error is one value for the whole run, and with `dwell` a run of N > L rows
    is weighted √(L/N): it weighs as much as L samples (`locate.dwell_weights`, L =
    `locate.DWELL_WEIGHT`).
    Counted N times, the few long runs of a sticking drum pulled the friction parameters to
    the positions the plant happened to stick at (the independent plant's strong Stribeck
    step: b 33 where it ran with 18.8, θ held out 1.74× its floor); counted once (1/√N),
    held-out θ of a Coulomb step went from 0.54× to 1.24× its floor, and weighing as 50
    samples another seed's Stribeck step took a Maxwell arm besides; taken as "anywhere
    within half a count", θ no longer told a slack line from a stiffer one with a parallel
    spring (docs/diagnosis_concealed_effects.md, sessions 19–20).  Linearised quantities
    (which parameters the data determine, standard errors) take the residual unweighted,
    with the correlated-noise model the weights stand for (τ_int of the quantiser's
    error), and held-out residuals stay as measured."""
    out = {}
    for ds, pred in zip(datasets, predictions(family, datasets, nominal, mechanisms)):
        for name, y in ds.measured.items():
            key = (ds.name, name)
            r = (y - pred.outputs[name]) / split.sigma[key]
            if dwell and key in split.dwell:
                r = r * split.dwell[key]
            out[key] = r
    return out


def residual_over_floor(res: dict, outputs=None) -> dict:
    """{output: RMS over its datasets} of normalised residuals `res` ({(dataset, output):
    (measured − model)/σ}): each output's residual ÷ its noise floor; `outputs` in the order
    given, else as they first appear."""
    outputs = list(outputs) if outputs is not None else list(dict.fromkeys(k[1] for k in res))
    return {o: float(np.sqrt(np.mean(np.concatenate([z for k, z in res.items() if k[1] == o])
                                     ** 2))) for o in outputs}


def over_comparison(res: dict, split: Split, comparison: dict) -> dict:
    """Normalised residuals `res` (÷ each output's noise floor) rescaled to the comparison
    floors (`comparison_floors`) the verdict tests them against."""
    return {k: z * split.sigma[k] / comparison[k].sigma for k, z in res.items()}


def tested_over_floor(family, split: Split, nominal: dict, mechanisms: dict) -> dict:
    """{output: held-out RMS residual ÷ the floor the verdict would test it against} of a
    model: its comparison floors (on a moving carriage θ's holds the noise the measured
    carriage carries in), as the verdict's level test takes them for the final model."""
    res = normalised_residuals(family, split.validation, split, nominal, mechanisms)
    comparison = comparison_floors(family, split, nominal, mechanisms)
    return residual_over_floor(over_comparison(res, split, comparison))


def _stack(res: dict) -> np.ndarray:
    return np.concatenate([v for v in res.values()])


def _pack(nominal, mechanisms, free):
    return np.array([(nominal[n] if m is None else mechanisms[m][n]) / s
                     for m, n, s, _, _ in free])


def _unpack(x, nominal, mechanisms, free):
    nom = dict(nominal)
    mech = {k: dict(v) for k, v in mechanisms.items()}
    for xi, (m, n, s, _, _) in zip(x, free):
        if m is None:
            nom[n] = float(xi * s)
        else:
            mech.setdefault(m, {})[n] = float(xi * s)
    return nom, mech


def fit(family: ModelFamily, split: Split, nominal: dict, mechanisms: dict,
        new: str | None = None, max_nfev: int = FIT_NFEV, hold_nominal: bool = False,
        seed: Fit | None = None) -> Fit:
    """Bounded least squares of the re-estimated nominal (unless `hold_nominal`; then only
    `new`'s screen partners, family.screen_partners), the accepted mechanisms and `new`.

    Starts: the family's initial guesses for `new` at `nominal` and, when the nominal is
    free, at the model file's values too.  The best start by its cost is refined (the best
    two for a NONSMOOTH term, and the best once more after a pattern search of the new
    term's parameters); `seed` (e.g. the screening fit of `new`) and each of its
    alternatives are refined as well."""
    datasets = split.estimation
    partners = family.screen_partners(new) if new else ()
    free = [(None, s.name, s.scale, s.lower, s.upper) for s in split.nominal_specs
            if not hold_nominal or s.name in partners]
    for mech in list(mechanisms) + ([new] if new else []):
        for s in family.parameter_specs(mech, datasets):
            free.append((mech, s.name, s.scale, s.lower, s.upper))
    starts = [(nominal, mechanisms)]
    if new:
        guesses = family.initial_guesses(new, datasets)
        starts = [(nominal, dict(mechanisms, **{new: g})) for g in guesses]
        # the new term may be what moved the re-estimated nominal (a static friction taken
        # for a larger Coulomb level): start from the nominal as the model file gives it too
        given = dict(nominal, **{f[1]: family.nominal[f[1]] for f in free if f[0] is None})
        if given != nominal:
            starts += [(given, dict(mechanisms, **{new: g})) for g in guesses]
    seeds = [] if seed is None else [(f.nominal, f.mechanisms)
                                     for f in (seed, *seed.alternatives)]

    def resid(x):
        nom, mech = _unpack(x, nominal, starts_mech[0], free)
        return _stack(normalised_residuals(family, datasets, split, nom, mech))

    if not free:
        r = _stack(normalised_residuals(family, datasets, split, nominal, mechanisms))
        return Fit(dict(nominal), dict(mechanisms), float(r @ r), r.size)
    lo = np.array([f[3] / f[2] for f in free])
    hi = np.array([f[4] / f[2] for f in free])

    def costed(points):
        out = []
        for n0, s in points:
            x0 = np.clip(_pack(n0, s, free), lo, hi)
            nom, mech = _unpack(x0, nominal, s, free)
            key = _memo_key('cost', nom, mech)
            if key not in split.memo:
                r = _stack(normalised_residuals(family, datasets, split, nom, mech))
                split.memo[key] = float(r @ r)
            out.append((split.memo[key], x0, s))
        return sorted(out, key=lambda c: c[0])

    costs = costed(starts)
    refine = costs[:2 if new in NONSMOOTH else 1] + costed(seeds)
    if new in NONSMOOTH:
        # the best start once more after a pattern search of the new term's parameters
        cost0, x0, s = min(refine, key=lambda c: c[0])
        starts_mech = [s]
        own = [i for i, f in enumerate(free) if f[0] == new]

        def searched_cost(x):
            key = _memo_key('sum of squares', *_unpack(x, nominal, s, free))
            if key not in split.memo:
                split.memo[key] = float(np.sum(resid(x) ** 2))
            return split.memo[key]
        key = _memo_key('pattern', nominal, s, tuple(free), x0.tobytes(), tuple(own))
        if key not in split.memo:
            split.memo[key] = _pattern_search(searched_cost, cost0, x0, own, lo, hi)
        searched = split.memo[key]
        if searched[0] < cost0:
            refine.append((*searched, s))
    results = []
    for cost0, x0, s in refine:
        starts_mech = [s]
        with np.errstate(invalid='ignore'):
            x0 = np.where(np.isfinite(lo) & (x0 <= lo), lo + 1e-9 * np.maximum(1, abs(lo)), x0)
            x0 = np.where(np.isfinite(hi) & (x0 >= hi), hi - 1e-9 * np.maximum(1, abs(hi)), x0)
        key = _memo_key('least_squares', nominal, s, tuple(free), x0.tobytes(), max_nfev)
        if key not in split.memo:
            sol = least_squares(resid, x0, bounds=(lo, hi), method='trf', diff_step=1e-3,
                                max_nfev=max_nfev, x_scale='jac', workers=_COLUMNS.map)
            split.memo[key] = (sol.x, float(sol.fun @ sol.fun), sol.nfev)
        x, cost, nfev = split.memo[key]
        if cost > cost0:
            x, cost = x0, cost0
        if not any(np.allclose(x, r[1], rtol=1e-6, atol=0) for r in results):
            results.append((cost, x, s, nfev))
    results.sort(key=lambda c: c[0])
    n = int(sum(len(d) * len(d.measured) for d in datasets))
    found = [Fit(*_unpack(x, nominal, s, free), cost, n, nfev) for cost, x, s, nfev in results]
    return Fit(found[0].nominal, found[0].mechanisms, found[0].cost, n,
               sum(f.nfev for f in found), tuple(found[1:]))


def _memo_key(kind: str, nominal: dict, mechanisms: dict, *more) -> tuple:
    """What a step of `fit` depends on, exactly: its kind, the parameter values (of a cost;
    of a search, those it starts from, the free ones among them overwritten) and anything
    else the step takes (`more`: which parameters are free with their scales and bounds, the
    scaled start's bytes, ...)."""
    return (kind, tuple(sorted(nominal.items())),
            tuple(sorted((m, tuple(sorted(p.items()))) for m, p in mechanisms.items())), *more)


NONSMOOTH = ('time_delay', 'input_saturation', 'slack', 'stribeck_friction',
             'cable_viscoelastic')
PATTERN_STEP = math.log(1.4)   # first move of the pattern search: ×/÷ 1.4
PATTERN_MIN_STEP = 0.01        # ... until moves of 1 % improve nothing
PATTERN_EVALS = 40             # most model evaluations per start


def _pattern_search(cost, c0: float, x0: np.ndarray, coords: list[int], lo: np.ndarray,
                    hi: np.ndarray, evals_max: int = PATTERN_EVALS):
    """Compass search of the new term's parameters `coords` (scaled values, all positive in
    the library's NONSMOOTH terms) by factors e^±step, the step halved when no move helps.

    The output-error cost of a non-smooth term is a narrow valley in its parameters (a
    Stribeck static level within a few per cent of the plant's, a breakaway speed within
    ±0.05 decade): the least-squares Jacobian, taken by finite differences across
    stick–slip events, points anywhere there, while a move that lowers the cost is found by
    trying it.  Moves stay within the fit's bounds `lo`, `hi`.  Returns (cost, x)."""
    x, c = x0.copy(), c0
    step, evals = PATTERN_STEP, 0
    coords = [i for i in coords if x[i] > 0 and lo[i] >= 0]
    while step >= PATTERN_MIN_STEP and evals < evals_max and coords:
        moved = False
        for i in coords:
            for sign in (1.0, -1.0):
                if evals >= evals_max:
                    break
                trial = x.copy()
                trial[i] = min(max(x[i] * math.exp(sign * step), lo[i]), hi[i])
                if trial[i] == x[i]:
                    continue
                ct = cost(trial)
                evals += 1
                if ct < c:
                    x, c, moved = trial, ct, True
                    break
        if not moved:
            step /= 2
    return c, x


def held_out_test(before: dict, after: dict, tau: float | dict, weights: dict | None = None,
                  n_flips: int = FLIPS) -> tuple[float, float]:
    """One-sided sign-flip (permutation) test that `after` has the smaller mean-square
    normalised residual on the held-out data.

    Each validation series (dataset, output) is cut into contiguous blocks of
    max(50·τ_int, n/MAX_BLOCKS) samples, but at least MIN_BLOCKS blocks: long against the noise
    correlation, so that blocks are close to independent, and no shorter than 1/MAX_BLOCKS of
    the series, so that slow structure in the residual difference cannot fake many
    independent pieces of evidence.  Per series, the statistic is the signed-rank sum of the
    block differences d_b = mean(before²) − mean(after²), Σ sign(d_b)·rank|d_b|, over its
    maximum N(N+1)/2: robust to a few blocks that dominate (where a t-test on the d_b loses
    its power), unit-free, and unchanged in distribution whatever the output.  Series are
    combined with `weights` (e.g. from the estimation data, which are independent of the
    held-out noise; default 1).  Under H0 (no held-out improvement) every d_b is symmetric
    about zero; the ranks depend only on |d_b|, so flipping signs gives the exact null
    distribution: p is the share of sign assignments whose statistic reaches the observed
    one (all 2^B for B ≤ 16 blocks, else FLIPS random ones with a fixed seed, the observed one
    counted, so p ≥ 1/(FLIPS + 1)).  `tau` is one τ_int for all series or {series: τ_int}.
    Returns (statistic, p)."""
    scores, coefs = [], []
    for key in before:
        a, b = before[key], after[key]
        t = tau.get(key, 1.0) if isinstance(tau, dict) else tau
        w = 1.0 if weights is None else float(weights.get(key, 0.0))
        n = a.size
        block = int(max(50 * t, n // MAX_BLOCKS, 1))
        block = int(min(block, max(n // MIN_BLOCKS, 1)))
        nb = n // block
        if nb < 1 or not w > 0:
            continue
        d = np.array([np.mean(a[i * block:(i + 1) * block] ** 2) -
                      np.mean(b[i * block:(i + 1) * block] ** 2) for i in range(nb)])
        live = d != 0
        if not live.any():
            continue
        d = d[live]
        ranks = stats.rankdata(np.abs(d))
        scores.append(np.sign(d) * ranks)
        coefs.append(np.full(d.size, w / (d.size * (d.size + 1) / 2)))
    if not scores:
        return 0.0, 1.0
    x = np.abs(np.concatenate(scores)) * np.concatenate(coefs)
    sign = np.sign(np.concatenate(scores))
    stat = float(x @ sign)
    m = x.size
    tol = 1e-12 * float(np.sum(x))
    if m <= 16:
        signs = 1.0 - 2.0 * ((np.arange(2 ** m)[:, None] >> np.arange(m)) & 1)
        p = float(np.mean(signs @ x >= stat - tol))
    else:
        rng = np.random.default_rng(20260)
        hits = 0
        for i in range(0, n_flips, 4096):
            k = min(4096, n_flips - i)
            hits += int(np.sum(rng.choice((-1.0, 1.0), size=(k, m)) @ x >= stat - tol))
        p = float((1 + hits) / (n_flips + 1))
    return stat, p


def _normalized_residuals(family, split, before: Fit, after: Fit):
    """(dataset, output, prediction before, residual/σ before, residual/σ after) for every
    estimation series, the two fits compared on the same data."""
    for ds in split.estimation:
        pb = family.predict(ds, before.nominal, before.mechanisms)
        pa = family.predict(ds, after.nominal, after.mechanisms)
        for out, y in ds.measured.items():
            sigma = split.sigma[(ds.name, out)]
            yield ds, out, pb, (y - pb.outputs[out]) / sigma, (y - pa.outputs[out]) / sigma


def held_out_weights(family, split, before: Fit, after: Fit) -> dict:
    """Weight of every validation series in `held_out_test`: √(expected held-out gain), the
    estimation data's RSS reduction per sample for that output (≥ 0) times the series'
    length.  The estimation data are independent of the held-out noise, so the test stays
    exact; an output on which the term does nothing gets no weight and adds no noise."""
    gain, count = {}, {}
    for _, out, _, rb, ra in _normalized_residuals(family, split, before, after):
        gain[out] = gain.get(out, 0.0) + float(rb @ rb - ra @ ra)
        count[out] = count.get(out, 0) + rb.size
    return {(ds.name, out): float(np.sqrt(max(gain.get(out, 0.0), 0.0) / count[out] *
                                          ds.measured[out].size))
            for ds in split.validation for out in ds.measured if out in count}


def rmse(family, datasets, nominal, mechanisms, output=None) -> dict:
    """RMSE [unit of each output] over the datasets, per output."""
    acc = {}
    for ds in datasets:
        pred = family.predict(ds, nominal, mechanisms)
        for name, y in ds.measured.items():
            e = y - pred.outputs[name]
            s, n = acc.get(name, (0.0, 0))
            acc[name] = (s + float(e @ e), n + e.size)
    return {k: float(np.sqrt(s / n)) for k, (s, n) in acc.items()}


def _contribution(family, datasets, fit_a: Fit, fit_b: Fit) -> np.ndarray:
    """Change of the normalised model output from fit_a to fit_b (estimation data)."""
    parts = []
    for ds in datasets:
        pa = family.predict(ds, fit_a.nominal, fit_a.mechanisms)
        pb = family.predict(ds, fit_b.nominal, fit_b.mechanisms)
        for name in ds.measured:
            parts.append((pb.outputs[name] - pa.outputs[name]) /
                         np.std(ds.measured[name]) if np.std(ds.measured[name]) > 0 else 0)
    return np.concatenate(parts)


@one_blas_thread
def diagnose(family: ModelFamily, data: list[Dataset], validate: list[Dataset] | None = None,
             max_terms: int = MAX_TERMS, candidates: list[str] | None = None) -> dict:
    """Run the whole diagnosis.  Returns a dict with the report content ('report') and the
    arrays the plots need ('plots')."""
    t0 = time.perf_counter()
    split = split_data(family, data, validate)
    lib = [m for m in (candidates or LIBRARY)]
    revealable, hidden = [], {}
    for m in lib:
        ok, why = family.can_reveal(m, split.estimation)
        if ok:
            revealable.append(m)
        else:
            hidden[m] = why
    nominal0 = dict(family.nominal)
    mech0 = {k: dict(v) for k, v in family.mechanisms.items()}
    raw_val = rmse(family, split.validation, nominal0, mech0)
    ident = identify(family, split, nominal0, mech0)
    split.nominal_specs = calibration.specs(family, ident.chosen)
    represented = calibration.equivalent_mechanisms(family, ident.chosen)
    for m in represented:
        if m in revealable:
            revealable.remove(m)
    base = calibrate(family, split, nominal0, mech0)
    held = {k: {'model_value': family.nominal[k], 'pushed_to': v, 'released_with': None,
                'why': f'the fit pushed it to the edge of its range ({calibration.RANGE:g}× '
                       'the model value either way): no parameter error, a stand-in for '
                       'something the model lacks'}
            for k, v in split.held.items()}
    res_est = normalised_residuals(family, split.estimation, split, base.nominal,
                                   base.mechanisms)
    res_val = normalised_residuals(family, split.validation, split, base.nominal,
                                   base.mechanisms)
    measured_est = normalised_residuals(family, split.estimation, split, base.nominal,
                                        base.mechanisms, dwell=False) if split.dwell else res_est
    n_eff = sum(v.size / split.tau[key] for key, v in res_est.items())
    tau = sum(v.size for v in res_est.values()) / n_eff
    rss_current = _rss(res_est)
    baseline = {'rmse': rmse(family, split.estimation, base.nominal, base.mechanisms),
                'validation_rmse': rmse(family, split.validation, base.nominal, base.mechanisms),
                'validation_rmse_nominal_as_given': raw_val,
                'calibrated': {k: base.nominal[k] for k in ident.chosen
                               if k not in split.held},
                'held_at_model_value': held,
                'identifiability': ident.table,
                'normalised_rms_estimation': _normalised_rms(measured_est),
                'normalised_rms_validation': _normalised_rms(res_val)}
    location = locate_all(family, split, base)
    current = base
    findings = []
    steps = [{'model': 'baseline', 'nominal': base.nominal, 'mechanisms': base.mechanisms}]
    remaining = [m for m in revealable]
    rejected = []
    for _ in range(max_terms):
        if not remaining:
            break
        cand = {}
        present = set(current.mechanisms) | set(family.nominal_terms())
        # screen every candidate with the nominal held, then re-fit the most promising with
        # the re-estimated nominal free (a term must beat what the parameters already do)
        # ... held where the calibration left it and also where the model file gives it: the
        # calibration may have absorbed the missing term into distorted parameters (a delay
        # taken for ten times the inertia), and then only the given values let it show
        # (the best few of each screen are re-fitted: held at the given values, a term cannot
        # beat the calibration, and only the re-fit shows what it is worth); which parameters
        # took the term's part is not known, so each of GIVEN_MOVES gives a start
        givens = []
        for move in GIVEN_MOVES:
            given = _given_nominal(family, split, current, move)
            if given is not None and all(given.nominal != g.nominal for g in givens):
                givens.append(given)
        from_given = [{} for _ in givens]
        for m in remaining:
            if set(LIBRARY[m].requires) <= present:
                _try_candidate(family, split, current, m, rss_current, n_eff, cand, True)
                for given, screen in zip(givens, from_given):
                    _try_candidate(family, split, given, m, rss_current, n_eff, screen, True)
        screens = [cand, *from_given]
        if split.nominal_specs:
            for screen in screens:
                for m in _refitted(screen, current.cost):
                    _try_candidate(family, split, current, m, rss_current, n_eff, screen,
                                   False, seed=screen[m][1])
        # each term's fits from the screens, the better first (by ΔBIC): when the better
        # one does not hold on the held-out data, the next is tried
        fits = {m: sorted([c[m] for c in screens if m in c], key=lambda f: -f[0])
                for m in set().union(*screens)}
        cand = {m: f[0] for m, f in fits.items()}
        if not cand:
            break
        # a term whose fitted parameter sits at a bound of its range stands in for something
        # it does not describe (a quadratic friction at its largest coefficient taking the
        # place of a tanh law): among the terms worth ΔBIC > BIC_THRESHOLD, those inside
        # their ranges come first; ties (mechanisms the data cannot separate at all) go to
        # the library's order
        bound = {m: _at_bounds(family, split, m, cand[m][1]) for m in cand}
        ranked = sorted(cand, key=lambda m: (not (cand[m][0] > BIC_THRESHOLD and not bound[m]),
                                             -round(cand[m][0], 1), list(LIBRARY).index(m)))
        best = ranked[0]
        fits[best] = _profiled(family, split, best, fits[best], rss_current, n_eff)
        cand[best] = fits[best][0]
        val_before = normalised_residuals(family, split.validation, split, current.nominal,
                                          current.mechanisms)
        ms_b = float(_stack(val_before) @ _stack(val_before))
        rm_before = rmse(family, split.validation, current.nominal, current.mechanisms)
        tried = []
        for dbic, fbest in fits[best]:
            val_after = normalised_residuals(family, split.validation, split, fbest.nominal,
                                             fbest.mechanisms)
            tstat, p_val = held_out_test(val_before, val_after, split.tau,
                                         held_out_weights(family, split, current, fbest))
            ms_a = float(_stack(val_after) @ _stack(val_after))
            accepted = dbic > BIC_THRESHOLD and p_val < HELD_OUT_ALPHA and ms_a < ms_b
            tried.append({'delta_bic': dbic, 'held_out_p': p_val,
                          'validation_normalised_ms_ratio': ms_a / ms_b})
            if accepted or dbic <= BIC_THRESHOLD:
                break
        ranking = [{'mechanism': m, 'delta_bic': cand[m][0], 'at_bound': bound[m]}
                   for m in ranked]
        logger.info('step %d: best %s ΔBIC %.1f held-out p %.3g → %s', len(findings) + 1,
                    best, dbic, p_val, 'accepted' if accepted else 'rejected')
        if not accepted:
            # the evidence of its best fit (by ΔBIC), not of the last one tried: a later
            # start can end far off (ΔBIC −7833 where the best had +14)
            first = fits[best][0][1]
            rejected.append({'mechanism': best, **tried[0],
                             'validation_rmse_before': rm_before,
                             'validation_rmse_after': rmse(family, split.validation,
                                                           first.nominal, first.mechanisms),
                             'fits_tried': tried, 'ranking': ranking})
            break
        rm_after = rmse(family, split.validation, fbest.nominal, fbest.mechanisms)
        contrib = _contribution(family, split.estimation, current, fbest)
        confusable = []
        for m in ranked[1:]:
            d_other, f_other = cand[m]
            if d_other <= BIC_THRESHOLD:
                continue
            c_other = _contribution(family, split.estimation, current, f_other)
            denom = np.linalg.norm(contrib) * np.linalg.norm(c_other)
            corr = float(contrib @ c_other / denom) if denom > 0 else 0.0
            if dbic - d_other < BIC_THRESHOLD or (corr > 0.9 and d_other > 0.5 * dbic):
                confusable.append({'mechanism': m, 'delta_bic': d_other,
                                   'contribution_correlation': corr,
                                   'separating_experiment': separating_experiment(best, m)})
        located = _where(family, split, current, fbest, location)
        located['signature'] = LIBRARY[best].signature
        located['baseline_regimes_above_floor'] = [
            g['regime'] for g in location['summary']['regime'][:5]]
        outside = family.regime_not_entered(best, split.estimation + split.validation,
                                            fbest.nominal, fbest.mechanisms)
        params = fbest.mechanisms[best]
        findings.append({
            'mechanism': best,
            'description': LIBRARY[best].description,
            'located': located,
            'evidence': {
                'delta_bic': dbic, 'bic_threshold': BIC_THRESHOLD,
                'n_eff': n_eff, 'tau_int': tau,
                'estimation_rss_ratio': float(fbest.cost / current.cost),
                'held_out_test': 'sign-flip permutation, signed ranks of block differences',
                'held_out_statistic': tstat, 'held_out_p': p_val,
                'held_out_alpha': HELD_OUT_ALPHA,
                'validation_normalised_ms_ratio': ms_a / ms_b,
                'why': _why(best, located, dbic, p_val, outside),
                'regime_not_entered': outside,
                'ranking': ranking},
            'parameters': {s.name: {'value': params[s.name], 'unit': s.unit,
                                    'bounds': [s.lower, s.upper]}
                           for s in family.parameter_specs(best, split.estimation)},
            'parameters_at_bound': bound[best],
            'validation_rmse_before': rm_before,
            'validation_rmse_after': rm_after,
            'confusable_with': confusable,
            'step': len(steps),
        })
        steps.append({'model': best, 'nominal': fbest.nominal, 'mechanisms': fbest.mechanisms})
        if fbest.freed:
            # determined with the term in place: re-estimated from now on
            split.nominal_specs = split.nominal_specs + calibration.specs(family, fbest.freed)
            for name in fbest.freed:
                ident.table[name]['re_estimated_with'] = best
            findings[-1]['re_estimated_with_it'] = list(fbest.freed)
        current = _release_held(family, split, fbest, best, held)
        rss_current = _rss(normalised_residuals(family, split.estimation, split,
                                                current.nominal, current.mechanisms))
        remaining.remove(best)
    current, pruned = _prune(family, split, current, findings, steps, n_eff)
    se, terms_se = standard_errors(family, split, current)
    _final_values(findings, current, terms_se)
    moved, unmoved = calibration.changes(nominal0, current.nominal, se, family.name,
                                         split.nominal_specs)
    _mark_stand_ins(moved, rejected, family.name)
    final_res = normalised_residuals(family, split.validation, split, current.nominal,
                                     current.mechanisms)
    outputs = list(dict.fromkeys(o for ds in split.validation for o in ds.measured))
    comparison = comparison_floors(family, split, current.nominal, current.mechanisms)
    test = verdicts.floor_test(over_comparison(final_res, split, comparison), comparison,
                               {ds.name: ds.inputs[_input_key(ds)] for ds in split.validation},
                               outputs)
    ratio = residual_over_floor(final_res, outputs)
    if test['at_floor']:
        verdict = 'missing_physics' if findings else 'adequate'
        unexplained = None
    else:
        verdict = 'unexplained'
        unexplained = _unexplained(family, split, current, rejected, findings, outputs)
    report = {
        'family': family.name,
        'model_source': family.source,
        'verdict': verdict,
        'primary_output': family.primary,
        'units': family.units,
        'data': {'estimation': [d.name for d in split.estimation],
                 'validation': [d.name for d in split.validation]},
        'noise_floor': {f'{k[0]}:{k[1]}': {'sigma': v.sigma, 'method': v.method,
                                            'tau_int': v.tau, 'estimates': v.estimates,
                                            'warning': v.warning}
                        for k, v in split.floors.items()},
        'noise_floor_primary': float(np.sqrt(np.mean([
            split.sigma[(d.name, family.primary)] ** 2 for d in split.validation]))),
        'warnings': sorted({v.warning for v in split.floors.values() if v.warning}),
        'baseline': baseline,
        'location': location['summary'],
        'parameter_changes': moved,
        're_estimated_unchanged': unmoved,
        'standard_errors': standard_error_note(test['at_floor']),
        'represented_by_nominal': {m: f'the same term as the re-estimated nominal {p}'
                                   for m, p in represented.items()},
        'findings': findings,
        'rejected': rejected,
        'pruned': pruned,
        'not_revealable': hidden,
        'floor_test': test,
        'comparison_floor': {f'{k[0]}:{k[1]}': {'sigma': v.sigma, 'method': v.method,
                                                 'over_output_floor': v.sigma /
                                                 split.sigma[k]}
                             for k, v in comparison.items()},
        'unexplained': unexplained,
        'final_model': {'nominal': current.nominal, 'mechanisms': current.mechanisms,
                        'document': family.to_document(current.nominal, current.mechanisms)},
        'final': {'rmse': rmse(family, split.estimation, current.nominal, current.mechanisms),
                  'validation_rmse': rmse(family, split.validation, current.nominal,
                                          current.mechanisms),
                  'normalised_rms_validation': float(np.sqrt(
                      _stack(final_res) @ _stack(final_res) / _stack(final_res).size)),
                  'residual_over_floor': ratio},
        'elapsed_s': time.perf_counter() - t0,
    }
    return {'report': report, 'split': split, 'steps': steps, 'location': location,
            'family': family}


def standard_error_note(at_floor: bool) -> dict:
    """What the parameters' standard errors are worth: linearised at the final fit with the
    noise at the floor, they hold only for a model whose held-out residual is at the floor.
    Above it (`unexplained`) they assume a form the data reject, and a parameter that stands
    in for what the model lacks can lie many of them from the plant's value (the independent
    plant's strong Stribeck step while θ's dwells counted sample by sample: τ_c 0.28 ± 0.03
    N m where the plant has 0.43)."""
    if at_floor:
        return {'conditional_on_model_form': False,
                'note': 'the final model is at the noise floor: the standard errors are those '
                        'of its parameters (linearised, noise at the floor)'}
    return {'conditional_on_model_form': True,
            'note': 'the final model is not at the noise floor: the standard errors assume its '
                    'form is right and understate the parameters\' errors; a parameter that '
                    'stands in for what the model lacks can lie many of them from the true '
                    'value'}


def comparison_floors(family, split: Split, nominal: dict, mechanisms: dict) -> dict:
    """Floor of the comparison measured − model per validation series: the output's noise
    floor, or, where the recording is periodic, what the period-to-period spread of the
    residual of the model (`nominal`, `mechanisms`) over the whole recording shows when
    that is larger.  A model error repeats with the excitation and cancels in that spread;
    the output noise and the noise a measured input carries into the prediction do not
    (locate.estimate_floor on the residual).

    With a measured input (a moving carriage's z) the floor is the output's noise plus the
    noise the input carries in, σ² + s_r² − s_y², s_r and s_y the period spreads of the
    residual and of the output itself: a settled plant read by an encoder repeats its counts
    every period (s_y = 0), so its quantisation error is in σ but in neither spread, and the
    spread of the residual alone left a model with the plant's own parameters 1.15× over
    that floor on the independent moving-carriage null (θ; 2 µm carriage noise through a
    369 kN/m line).  Where the output's floor is its period spread (σ = s_y) the two rules
    are one."""
    out = {}
    spread = {}
    for ds in split.validation:
        whole = split.whole.get(ds.name, ds)
        if whole.name not in spread:
            per = periodicity(whole)
            spread[whole.name] = {}
            if per is not None and per.periods >= 2:
                pred = family.predict(whole, nominal, mechanisms)
                for o, y in whole.measured.items():
                    residual = locate.estimate_floor(y - pred.outputs[o], per)
                    own = locate.period_spread(y, per)[0] if _moving(whole) else None
                    spread[whole.name][o] = residual, own
        for o in ds.measured:
            out[(ds.name, o)] = _comparison_floor(split.floors[(ds.name, o)],
                                                  *spread[whole.name].get(o, (None, None)))
    return out


def _comparison_floor(floor: locate.NoiseFloor, residual: locate.NoiseFloor | None,
                      own: float | None) -> locate.NoiseFloor:
    """An output's `floor` with what the period spread of the final residual (`residual`)
    shows beyond it; `own` the output's own period spread where a measured input moves
    (None where none does)."""
    if residual is None:
        return floor
    if own is not None:
        carried = max(residual.sigma ** 2 - own ** 2, 0.0)
        if carried == 0.0:
            return floor
        sigma = float(np.sqrt(floor.sigma ** 2 + carried))
        method = ('output noise and the noise measured inputs carry in (period-to-period '
                  'spread of the final residual less that of the output)')
        extra = {'residual spread': residual.sigma, 'output spread': own}
    elif residual.sigma > floor.sigma:
        sigma = residual.sigma
        method = ('period-to-period spread of the final residual (output noise and noise '
                  'carried in by measured inputs)')
        extra = {'residual spread': residual.sigma}
    else:
        return floor
    return locate.NoiseFloor(sigma, method, residual.tau, residual.dof,
                             dict(floor.estimates, **extra), residual.acf)


def _residual_function(family, split: Split, nominal: dict, mechanisms: dict, free: list):
    """x ↦ stacked normalised estimation residual as measured (dwells unweighted), x the
    parameters in `free` over their scale."""
    def residual(x):
        nom, mech = _unpack(x, nominal, mechanisms, free)
        return _stack(normalised_residuals(family, split.estimation, split, nom, mech,
                                           dwell=False))
    return residual


def _row_tau(split: Split) -> np.ndarray:
    """Each row's τ_int, in the order _stack puts the estimation residuals."""
    return np.concatenate([np.full(len(ds), split.tau[(ds.name, o)])
                           for ds in split.estimation for o in ds.measured])


def identify(family, split: Split, nominal: dict, mechanisms: dict
             ) -> calibration.Identifiability:
    """Which nominal parameters the estimation data determine (calibration.select), from the
    Jacobian at the nominal with respect to relative changes."""
    names = calibration.candidates(family)
    names += [n for n in family.calibrate if n not in names]
    if not names:
        return calibration.Identifiability([], {})
    free = [(None, n, max(abs(float(nominal[n])), 1e-12), -np.inf, np.inf) for n in names]
    residual = _residual_function(family, split, nominal, mechanisms, free)
    x0 = _pack(nominal, mechanisms, free)
    J, r0 = calibration.jacobian(residual, x0, 1e-3 * np.maximum(np.abs(x0), 1.0))
    return calibration.select(J, r0, names, _row_tau(split), list(family.calibrate))


def standard_errors(family, split: Split, fit_: Fit) -> tuple[dict, dict]:
    """Standard errors [their units] at `fit_` of the re-estimated nominal parameters and of
    the parameters of the mechanisms the diagnosis added ({mechanism: {parameter: SE}}),
    all free together, from the Jacobian (calibration.covariance, each series' rows with
    its own τ_int)."""
    free = [(None, s.name, s.scale, s.lower, s.upper) for s in split.nominal_specs]
    for mech in fit_.mechanisms:
        if mech in family.mechanisms:
            continue
        for s in family.parameter_specs(mech, split.estimation):
            free.append((mech, s.name, s.scale, s.lower, s.upper))
    if not free:
        return {}, {}
    residual = _residual_function(family, split, fit_.nominal, fit_.mechanisms, free)
    x0 = _pack(fit_.nominal, fit_.mechanisms, free)
    J, r0 = calibration.jacobian(residual, x0, 1e-3 * np.maximum(np.abs(x0), 1.0))
    C = calibration.covariance(J, r0, _row_tau(split))
    se = [float(np.sqrt(max(C[i, i], 0.0)) * f[2]) for i, f in enumerate(free)]
    terms: dict[str, dict] = {}
    for f, e in zip(free, se):
        if f[0] is not None:
            terms.setdefault(f[0], {})[f[1]] = e
    return {f[1]: e for f, e in zip(free, se) if f[0] is None}, terms


def _final_values(findings: list, fit_: Fit, terms_se: dict) -> None:
    """Each finding's parameters as the final model has them (`final_value`; a later step's
    joint fit moves them on from the value found) with their standard errors there."""
    for finding in findings:
        final = fit_.mechanisms.get(finding['mechanism'], {})
        for name, entry in finding['parameters'].items():
            entry['final_value'] = float(final.get(name, entry['value']))
            entry['standard_error'] = terms_se.get(finding['mechanism'], {}).get(name)


def _unexplained(family, split: Split, current: Fit, rejected: list, findings: list,
                 outputs: list) -> dict:
    """The residual above the floor that the library does not account for: where it is, how
    much a black-box term could explain, the closest mechanism, and the experiment."""
    location = locate_all(family, split, current)['summary']

    def rows(datasets):
        out = []
        for ds in datasets:
            pred = family.predict(ds, current.nominal, current.mechanisms)
            z = {o: (y - pred.outputs[o]) / split.sigma[(ds.name, o)]
                 for o, y in ds.measured.items()}
            out.append((ds.name, pred.regressors, z))
        return out

    box = verdicts.black_box(rows(split.estimation), rows(split.validation), outputs)
    closest = rejected[0] if rejected else None
    name = closest['mechanism'] if closest else None
    return {
        'location': {'time_segments': len(location['time']),
                     'regimes': len(location['regime']),
                     'top_regimes': [{'output': g['output'], 'regime': g['regime'],
                                      'mean_over_floor': g['mean_over_floor'],
                                      'mean_square_over_floor': g['mean_square_over_floor']}
                                     for g in location['regime'][:5]],
                     'frequency': location['frequency']},
        'black_box': box,
        'closest_mechanism': closest,
        'mechanisms_found': [f['mechanism'] for f in findings],
        'separating_experiment': verdicts.experiment(
            name, LIBRARY[name].signature if name else '',
            box['dominant_variable'] if box else None),
    }


def calibrate(family, split: Split, nominal: dict, mechanisms: dict,
              restarts: int = CALIBRATION_RESTARTS) -> Fit:
    """The baseline: the re-estimated nominal parameters fitted from the model file's values,
    then re-started from the fit with the parameters it moved by more than ABSORBED_MOVE put
    back at the file's values, while that start is better than the fit (a least-squares
    fit that wandered far can end in a poorer minimum than the way back offers).  The
    restarts are logged; no case of the quick list was shown to need one yet.  A parameter
    the fit pushes to an edge of its range (calibration.range_edges) leaves the re-estimated
    set (split.nominal_specs) for the rest of the diagnosis, held at the model file's value,
    and the others are fitted again; split.held records where the fit had put it."""
    base = _calibrate_within(family, split, nominal, mechanisms, restarts)
    edges = calibration.range_edges(family, split.nominal_specs, base.nominal)
    while edges:
        for name in edges:
            split.held[name] = base.nominal[name]
            logger.info('calibration pushed %s to the edge of its range (%.6g, model %.6g): '
                        'held at the model value', name, base.nominal[name],
                        family.nominal[name])
        split.nominal_specs = [s for s in split.nominal_specs if s.name not in edges]
        base = _calibrate_within(family, split, nominal, mechanisms, restarts)
        edges = calibration.range_edges(family, split.nominal_specs, base.nominal)
    return base


def _release_held(family, split: Split, current: Fit, accepted: str, held: dict) -> Fit:
    """Once a term is accepted, the parameters held at the model value (`calibrate`) are
    re-estimated again with it: when they all stay inside their ranges and the fit improves,
    the term was what they stood in for, and they are re-estimated from then on (marked
    released_with `accepted` in `held`); otherwise they stay held."""
    if not split.held:
        return current
    saved = list(split.nominal_specs)
    split.nominal_specs = saved + calibration.specs(family, list(split.held))
    trial = fit(family, split, current.nominal, current.mechanisms)
    if calibration.range_edges(family, split.nominal_specs, trial.nominal) or \
            not trial.cost < current.cost:
        split.nominal_specs = saved
        return current
    for name in split.held:
        held[name]['released_with'] = accepted
    logger.info('re-estimated again with %s: %s', accepted, ', '.join(split.held))
    split.held = {}
    return trial


def _calibrate_within(family, split: Split, nominal: dict, mechanisms: dict,
                      restarts: int) -> Fit:
    """`calibrate`'s fit and restarts over the current split.nominal_specs."""
    base = fit(family, split, nominal, mechanisms)
    for _ in range(restarts):
        start = _given_nominal(family, split, base)
        if start is None:
            break
        r = _stack(normalised_residuals(family, split.estimation, split, start.nominal,
                                        start.mechanisms))
        if not float(r @ r) < base.cost:
            break
        again = fit(family, split, start.nominal, mechanisms)
        logger.info('calibration restarted from the given values of the parameters it moved '
                    'far: cost %.6g → %.6g', base.cost, again.cost)
        if not again.cost < base.cost:
            break
        base = again
    return base


def _refitted(screen: dict, cost: float) -> list[str]:
    """The screened candidates re-fitted with the nominal free: the JOINT_REFITS of largest
    ΔBIC and the one whose fit lowered the least-squares cost most, when it took the current
    model's `cost` below COST_REFIT of it.  The two rankings differ when one output dominates
    the cost and another the evidence (ΔBIC counts a series by its effective samples): on
    the independent hardening's ramp-in record the screen with the Coulomb level held took
    the cost to 0.12× (θ) but left f_out a little worse, ΔBIC −34, and a Stribeck term was
    taken instead (`unexplained`, θ 3.4× its floor); re-fitted with the nominal free the
    hardening is worth ΔBIC +4035 and is named alone, k₃ within 2 % of the plant's."""
    by_bic = sorted(screen, key=lambda m: -screen[m][0])[:JOINT_REFITS]
    by_cost = min(screen, key=lambda m: screen[m][1].cost, default=None)
    if by_cost is None or by_cost in by_bic or not screen[by_cost][1].cost < COST_REFIT * cost:
        return by_bic
    return by_bic + [by_cost]


def _at_bounds(family, split: Split, m: str, fit_: Fit) -> list[str]:
    """Parameters of mechanism `m` in `fit_` that sit at a bound of their range (not at a
    bound set by what the substeps resolve, ParameterSpec.resolution)."""
    return [s.name for s in family.parameter_specs(m, split.estimation)
            if any(np.isclose(fit_.mechanisms[m][s.name], b, rtol=1e-6, atol=0.0)
                   for side, b in (('lower', s.lower), ('upper', s.upper))
                   if side != s.resolution)]


def _given_nominal(family, split: Split, current: Fit, move: float = ABSORBED_MOVE
                   ) -> Fit | None:
    """`current` with the re-estimated nominal parameters that moved by more than `move`
    (relative) back at the model file's values, the others where the calibration put them
    (a stiffness a few per cent off would swamp θ); None when none moved that far (a
    parameter error of a few per cent absorbs no mechanism)."""
    reset = {s.name: family.nominal[s.name] for s in split.nominal_specs
             if abs(current.nominal[s.name] - family.nominal[s.name]) >
             move * abs(family.nominal[s.name])}
    if not reset:
        return None
    return Fit(dict(current.nominal, **reset), current.mechanisms, math.inf, current.n)


def _try_candidate(family, split: Split, current: Fit, m: str, rss_current: dict,
                   n_eff: float, cand: dict, hold_nominal: bool, seed: Fit | None = None
                   ) -> None:
    """Fit candidate `m` on top of `current`; store (ΔBIC, fit) in cand[m] unless cand[m]
    already holds a better one.  ΔBIC is against `rss_current`, the model the search stands
    at, whatever the nominal `current` starts the fit from."""
    try:
        f = fit(family, split, current.nominal, current.mechanisms, new=m,
                max_nfev=SCREEN_NFEV if hold_nominal else FIT_NFEV, hold_nominal=hold_nominal,
                seed=seed)
    except (ValueError, FloatingPointError) as exc:
        logger.warning('fitting %s failed: %s', m, exc)
        return
    dbic = _evidence(family, split, f, m, rss_current, n_eff)
    if m not in cand or dbic > cand[m][0]:
        cand[m] = (dbic, f)


def _evidence(family, split: Split, f: Fit, m: str, rss_current: dict, n_eff: float) -> float:
    """ΔBIC of fit `f` of candidate `m` against `rss_current`, counting `m`'s parameters and
    the nominal ones it freed."""
    k = len(family.parameter_specs(m, split.estimation)) + len(f.freed)
    res_f = normalised_residuals(family, split.estimation, split, f.nominal, f.mechanisms)
    return _delta_bic(split, rss_current, res_f, k, n_eff)


def _profiled(family, split: Split, m: str, fits_m: list, rss_current: dict, n_eff: float
              ) -> list:
    """The best candidate's fits [(ΔBIC, fit)], the better PROFILED of them (non-smooth `m`)
    with the nominal parameters it determines re-estimated (`_profile`) where that raises the
    fit's ΔBIC (each freed parameter counted), the better first.
    A fit costing more than PROFILE_WORSE times the best of them is in another basin, and
    profiling did not bring one near the best (the independent Stribeck step, seeds 0–6:
    1.80 M → 1.64 M, 1.90 M → 1.90 M beside 16–20 k): it is left as it is."""
    if m not in NONSMOOTH:
        return fits_m
    out = list(fits_m)
    least = min(f.cost for _, f in fits_m)
    for i, (_, f) in enumerate(fits_m[:PROFILED]):
        if f.cost > PROFILE_WORSE * least:
            continue
        g = _profile(family, split, f, m)
        if g is not f:
            dbic = _evidence(family, split, g, m, rss_current, n_eff)
            if dbic > fits_m[i][0]:         # the freed parameters pay for themselves
                out[i] = (dbic, g)
    return sorted(out, key=lambda c: -c[0])


def _freeable(family, split: Split, f: Fit, m: str) -> list[str]:
    """Nominal parameters that are not re-estimated (left undetermined by the data without
    the term, not held at an edge) but that the data determine with `m` in the model at `f`
    (calibration.select over them, the re-estimated ones and `m`'s parameters forced)."""
    estimated = [s.name for s in split.nominal_specs]
    extra = [n for n in calibration.candidates(family)
             if n not in estimated and n not in split.held and n not in family.calibrate
             and n not in calibration.DROP_FIRST]
    if not extra:
        return []
    own = family.parameter_specs(m, split.estimation)
    free = ([(None, n, max(abs(float(f.nominal[n])), 1e-12), -np.inf, np.inf)
             for n in estimated + extra] +
            [(m, s.name, max(abs(float(f.mechanisms[m][s.name])), s.scale * 1e-6),
              -np.inf, np.inf) for s in own])
    names = estimated + extra + [f'{m}.{s.name}' for s in own]
    residual = _residual_function(family, split, f.nominal, f.mechanisms, free)
    x0 = _pack(f.nominal, f.mechanisms, free)
    J, r0 = calibration.jacobian(residual, x0, 1e-3 * np.maximum(np.abs(x0), 1.0))
    chosen = calibration.select(J, r0, names, _row_tau(split),
                                [n for n in names if n not in extra]).chosen
    return [n for n in extra if n in chosen]


def _profile(family, split: Split, f: Fit, m: str) -> Fit:
    """`f` (a fit of the non-smooth term `m`) with the nominal parameters that `m` makes
    determined (`_freeable`) re-estimated too, when that lowers the cost.

    Each such parameter is profiled: set to each of PROFILE_POINTS values over ×/÷
    e^PROFILE_SPAN of its value, `m`'s parameters pattern-searched at each (_pattern_search),
    and the best point refined by least squares with it free.  The output-error cost of a
    sticking drum jumps wherever a stick moves by a sample or a slip is lost, so neither a
    finite-difference Jacobian nor a search of one coordinate at a time follows its valley,
    which runs diagonally in (b, v_s): on the independent strong Stribeck step, seed 3, the
    model file's b (20.03; the plant's 18.02, left undetermined without the term) cost 204 k,
    b 17–18.5 with v_s searched 28–90 k, the plant's own values 16 k."""
    names = _freeable(family, split, f, m)
    if not names:
        return f
    specs_ = calibration.specs(family, names)
    own = family.parameter_specs(m, split.estimation)
    lo = np.array([s.lower / s.scale for s in own])
    hi = np.array([s.upper / s.scale for s in own])

    def cost(nom, mech):
        r = _stack(normalised_residuals(family, split.estimation, split, nom, mech))
        return float(r @ r)

    def own_cost(nom):
        def c(x):
            return cost(nom, dict(f.mechanisms, **{m: {s.name: float(xi * s.scale)
                                                       for s, xi in zip(own, x)}}))
        return c

    points = []
    x0 = np.array([f.mechanisms[m][s.name] / s.scale for s in own])
    for spec in specs_:
        for factor in np.exp(np.linspace(-PROFILE_SPAN, PROFILE_SPAN, PROFILE_POINTS)):
            value = min(max(f.nominal[spec.name] * factor, spec.lower), spec.upper)
            nom = dict(f.nominal, **{spec.name: float(value)})
            c0 = cost(nom, f.mechanisms)
            c, x = _pattern_search(own_cost(nom), c0, x0, list(range(len(own))), lo, hi,
                                   PROFILE_EVALS)
            points.append((c, nom, x))
    c, nom, x = min(points, key=lambda p: p[0])
    mech = dict(f.mechanisms, **{m: {s.name: float(xi * s.scale) for s, xi in zip(own, x)}})
    saved = split.nominal_specs
    split.nominal_specs = list(saved) + specs_
    try:
        refined = fit(family, split, nom, mech)
    finally:
        split.nominal_specs = saved
    logger.info('%s: %s profiled (cost %.6g → %.6g, refined %.6g)', m, ', '.join(names),
                f.cost, c, refined.cost)
    if not refined.cost < f.cost:
        return f
    return Fit(refined.nominal, refined.mechanisms, refined.cost, refined.n,
               f.nfev + refined.nfev, f.alternatives, tuple(names))


def _mark_stand_ins(moved: list, rejected: list, family_name: str) -> None:
    """Mark the parameter changes larger than ABSORBED_MOVE that may stand in for a
    candidate worth ΔBIC > BIC_THRESHOLD on the estimation data which did not hold on the
    held-out data: the data favour both, and the change is reported as a parameter error
    only because the term lost the held-out test (seed 1's strong 10 ms delay, taken for b
    3.8× the model's: the lag of an overdamped drum).  Adds `may_stand_in_for` to those
    entries: the mechanism, its ΔBIC and the experiment that would tell them apart."""
    close = [r for r in rejected if r['delta_bic'] > BIC_THRESHOLD]
    as_term = {p: m for m, p in calibration.NOMINAL_EQUIVALENT.get(family_name, {}).items()}
    for change in moved:
        if close and abs(change['relative_change']) > ABSORBED_MOVE:
            term = as_term.get(change['parameter'], change['parameter'])
            change['may_stand_in_for'] = [
                {'mechanism': r['mechanism'], 'delta_bic': r['delta_bic'],
                 'held_out_p': r['held_out_p'],
                 'separating_experiment': separating_experiment(r['mechanism'], term)}
                for r in close]


def _normalised_rms(res: dict) -> float:
    """RMS of the stacked normalised residuals (1 at the noise floor)."""
    r = _stack(res)
    return float(np.sqrt(r @ r / r.size))


def _rss(res: dict) -> dict:
    """{series: residual sum of squares} of normalised residuals."""
    return {key: float(v @ v) for key, v in res.items()}


def _delta_bic(split, rss_small: dict, res_big: dict, k: int, n_eff: float) -> float:
    """ΔBIC of the bigger model (its normalised residuals res_big) over the smaller (its
    per-series RSS), with k more parameters (per-series n_eff, see the module text)."""
    return float(sum(v.size / split.tau[key] *
                     np.log(max(rss_small[key], 1e-300) / max(float(v @ v), 1e-300))
                     for key, v in res_big.items()) - k * np.log(n_eff))


def _prune(family, split, current: Fit, findings: list, steps: list, n_eff: float):
    """Backward elimination after the forward search: a term accepted early can become
    redundant once later terms are in (a viscous term standing in for Coulomb plus quadratic
    friction until both are found).  Every accepted term is dropped in turn, the rest
    re-fitted; the term whose removal costs least is removed if keeping it is not worth
    ΔBIC > BIC_THRESHOLD; repeat.  Removed terms leave `findings` and are listed with the
    evidence."""
    pruned = []
    while len(findings) >= 2:
        res_full = normalised_residuals(family, split.estimation, split, current.nominal,
                                        current.mechanisms)
        costs = []
        for f in findings:
            m = f['mechanism']
            rest = {k: v for k, v in current.mechanisms.items() if k != m}
            reduced = fit(family, split, current.nominal, rest)
            res_red = normalised_residuals(family, split.estimation, split, reduced.nominal,
                                           reduced.mechanisms)
            k = len(family.parameter_specs(m, split.estimation))
            costs.append((_delta_bic(split, _rss(res_red), res_full, k, n_eff), m, reduced))
        keep, m, reduced = min(costs, key=lambda c: c[0])
        if keep > BIC_THRESHOLD:
            break
        logger.info('pruning %s: keeping it is worth only ΔBIC %.1f', m, keep)
        pruned.append({'mechanism': m, 'delta_bic_keep': keep,
                       'why': f'once the other accepted terms are in, {m} is worth only '
                              f'ΔBIC = {keep:.1f} ≤ {BIC_THRESHOLD} on the estimation data'})
        findings[:] = [f for f in findings if f['mechanism'] != m]
        current = reduced
        steps.append({'model': f'without {m}', 'nominal': reduced.nominal,
                      'mechanisms': reduced.mechanisms})
    return current, pruned


def locate_all(family, split: Split, fit_: Fit) -> dict:
    """Location of the residual of `fit_` on the estimation data, per dataset and output."""
    summary = {'time': [], 'frequency': [], 'regime': []}
    detail = []
    for ds in split.estimation:
        pred = family.predict(ds, fit_.nominal, fit_.mechanisms)
        per = split.periodic.get(ds.name)
        for out, y in ds.measured.items():
            sigma = split.sigma[(ds.name, out)]
            tau = split.tau[(ds.name, out)]
            r = y - pred.outputs[out]
            z = r / sigma
            segs = locate.locate_time(z, tau, dataset=ds.name, t=ds.t)
            freq = locate.locate_frequency(r, ds.inputs[_input_key(ds)], sigma, ds.dt, per)
            regs = locate.locate_regimes(z, tau, pred.regressors, ds.dt)
            for s in segs:
                if s['significant']:
                    summary['time'].append(dict(s, output=out))
            summary['frequency'].append({'dataset': ds.name, 'output': out,
                                         'method': freq['method'], 'classes': freq['classes']})
            for g in sorted(regs, key=lambda g: min(g['p_bias'], g['p_mean_square'])):
                if g['significant']:
                    summary['regime'].append(dict(g, dataset=ds.name, output=out))
            detail.append({'dataset': ds.name, 'output': out, 'segments': segs,
                           'frequency': freq, 'regimes': regs, 't': ds.t, 'residual': r,
                           'sigma': sigma})
    summary['time'] = summary['time'][:40]
    summary['regime'] = summary['regime'][:40]
    summary['exceeds_floor'] = bool(summary['time'] or summary['regime'] or any(
        c.get('significant_lines', 0) or c.get('significant', False)
        for f in summary['frequency'] for c in f['classes'].values()))
    return {'summary': summary, 'detail': detail}


def _where(family, split, before: Fit, after: Fit, location: dict) -> dict:
    """Where the accepted term acts: the regimes and segments in which it removes the most
    residual (mean square over the floor before → after), from the estimation data."""
    gains = []
    for ds, out, pb, zb, za in _normalized_residuals(family, split, before, after):
        for label, mask in locate.regime_bins(pb.regressors, ds.dt):
            gains.append({'where': f'{out}, {label}', 'dataset': ds.name,
                          'ms_before': float(np.mean(zb[mask] ** 2)),
                          'ms_after': float(np.mean(za[mask] ** 2)),
                          'mean_before': float(np.mean(zb[mask]))})
        edges = np.linspace(0, len(ds), 11).astype(int)
        for a, b in zip(edges[:-1], edges[1:]):
            gains.append({'where': f'{out}, t = {ds.t[a]:.2f} … {ds.t[b - 1]:.2f} s',
                          'dataset': ds.name,
                          'ms_before': float(np.mean(zb[a:b] ** 2)),
                          'ms_after': float(np.mean(za[a:b] ** 2)),
                          'mean_before': float(np.mean(zb[a:b]))})
    for g in gains:
        g['reduction'] = g['ms_before'] - g['ms_after']
    gains.sort(key=lambda g: -g['reduction'])
    return {'regimes': [g for g in gains if 't =' not in g['where']][:5],
            'segments': [g for g in gains if 't =' in g['where']][:3],
            'signature': None}


def _why(name, located, dbic, p, outside: str | None = None) -> str:
    """The finding's reason in a sentence; `outside` (family.regime_not_entered) says that
    the fitted term never entered its own regime, so the name is only the best of its
    look-alikes."""
    top = located['regimes'][0]['where'] if located['regimes'] else 'everywhere'
    why = (f'{name} explains the residual where its signature predicts '
           f'({LIBRARY[name].signature}); the largest reduction is in "{top}"; '
           f'ΔBIC = {dbic:.1f} on the estimation data, held-out p = {p:.2g}')
    if outside:
        why += (f'; but {outside}, so these records do not show {name} itself: the terms it '
                'cannot be told from may be what is there')
    return why
