"""The 0-1 test for chaos (Gottwald & Melbourne), on a point's strobe sequence.

It tells chaos from regular motion using the observable alone, with no tangent dynamics,
so it is independent of the top Lyapunov exponent. For a sequence φ_1 … φ_N (mean
removed) and a frequency c, the translation variables

    P_c(j) = Σ_{k ≤ j} φ_k exp(i k c)

stay bounded for regular motion (periodic or quasi-periodic: φ has a discrete spectrum,
and P_c is a sum of bounded oscillations unless c resonates with it) and diffuse like a
random walk for chaotic motion (a continuous spectrum). The mean square displacement
M_c(n), the mean of |P_c(j + n) − P_c(j)|² over j, then grows linearly in n for chaos and
stays bounded otherwise; its correlation with n, K_c, is near 1 or near 0. The median over
many c discards the few c that resonate with a regular sequence.

The correlation method and the median follow G. A. Gottwald, I. Melbourne, "On the
implementation of the 0-1 test for chaos", SIAM J. Appl. Dyn. Syst. 8 (2009) 129–145;
the mean is removed from φ, which is their modified M_c (D_c) for a centred sequence.
They take n up to N/10 for N in the thousands. A strobe record is often 100 periods, so n
runs here up to N/2 (``LAG_FRACTION``): with N = 100, a resonance then spans a c-interval
of about π/50 instead of π/10, and the median discards it. ``tests/test_zero_one.py``
pins what this gives on sequences of known nature.
"""

from __future__ import annotations

import numpy as np

#: Number of frequencies c, drawn once in (π/5, 4π/5) with a fixed seed, so that a point's
#: K does not depend on the batch it runs in.
N_FREQUENCIES = 64
FREQUENCIES = np.sort(np.random.default_rng(2009).uniform(np.pi / 5, 4 * np.pi / 5,
                                                          N_FREQUENCIES))
#: Largest lag n of M_c(n), as a fraction of the sequence length.
LAG_FRACTION = 0.5
#: Shortest sequence the test is run on.
MIN_LENGTH = 20
#: K above this is chaos (Gottwald & Melbourne's convention: K → 1 chaos, K → 0 regular).
K_CHAOS = 0.5
#: Band periods looked for (:func:`band_period`), and the share of the best one's
#: explained variance that a smaller period must reach to be taken.
MAX_BANDS = 6
BAND_SHARE = 0.9
#: Sequences per vectorised batch (bounds the memory: about 0.2 MB per sequence at N = 100).
BATCH = 256


def zero_one_k(series: np.ndarray) -> np.ndarray:
    """K of the 0-1 test for each row of ``series`` (P, N): the median over the
    frequencies c of the correlation between n and M_c(n), n = 1 … ⌊N·LAG_FRACTION⌋.

    NaN for a row that has a non-finite value, is constant, or is shorter than MIN_LENGTH.
    """
    series = np.asarray(series, dtype=np.float64)
    if series.ndim != 2:
        raise ValueError(f"series must be (P, N), got shape {series.shape}")
    k = np.full(series.shape[0], np.nan)
    n_total = series.shape[1]
    if n_total < MIN_LENGTH:
        return k
    finite = np.all(np.isfinite(series), axis=1)
    rows = np.nonzero(finite)[0]
    rows = rows[np.ptp(series[rows], axis=1) > 0]
    for start in range(0, rows.size, BATCH):
        take = rows[start:start + BATCH]
        k[take] = _median_correlation(without_bands(series[take]))
    return k


def band_period(series: np.ndarray) -> np.ndarray:
    """The band period k ≤ MAX_BANDS of each row (P, N): the smallest k whose k-periodic
    mean (the mean over every k-th value, by residue) explains at least BAND_SHARE of the
    variance that the best k explains; 1 where no k explains more than chance would."""
    n_total = series.shape[1]
    centred = series - series.mean(axis=1, keepdims=True)
    total = np.sum(centred ** 2, axis=1)
    explained = np.zeros((series.shape[0], MAX_BANDS + 1))
    for k in range(2, MAX_BANDS + 1):
        usable = n_total // k * k
        means = centred[:, :usable].reshape(series.shape[0], -1, k).mean(axis=1)
        with np.errstate(invalid="ignore", divide="ignore"):
            explained[:, k] = np.sum(means ** 2, axis=1) * (usable // k) / total
    best = explained.max(axis=1, keepdims=True)
    # chance: k random means of N/k values explain about k/N of the variance
    chance = 4.0 * MAX_BANDS / n_total
    k = np.argmax(explained >= BAND_SHARE * best, axis=1)
    return np.where(best[:, 0] > chance, k, 1)


def without_bands(series: np.ndarray) -> np.ndarray:
    """Each row with its band means removed (its mean, for k = 1): the 0-1 test then sees
    the motion within the bands. A chaotic attractor of k bands visited in turn (after a
    period-doubling cascade, or in a period-k window's crisis) has a strong k-periodic
    component, and over a short record its bounded oscillation in P_c hides the
    diffusion: K reads regular. Removing a periodic mean from a regular sequence leaves
    it regular."""
    k = band_period(series)
    out = series - series.mean(axis=1, keepdims=True)
    for period in np.unique(k[k > 1]):
        rows = np.nonzero(k == period)[0]
        for residue in range(period):
            block = out[rows, residue::period]
            out[rows, residue::period] = block - block.mean(axis=1, keepdims=True)
    return out


def _median_correlation(phi: np.ndarray) -> np.ndarray:
    """Median over c of corr(n, M_c(n)) for centred rows phi (B, N).

    M_c(n) is the mean over the N − n windows s … s + n − 1 (s = 1 … N − n) of
    |Σ_k φ_k exp(ikc)|² = Σ_d w_d(c) A_s(d, n), with w_0 = 1, w_d = 2 cos(dc), and
    A_s(d, n) the window's sum of the lag products φ_k φ_{k+d}. Their sum over s does not
    depend on c: it comes from two running sums of the lag products, and all c at once
    from one matrix product, in real arithmetic. Arrays run (position, lag, row), so that
    the running sums add whole contiguous planes.
    """
    n_total = phi.shape[1]
    n_lags = max(int(n_total * LAG_FRACTION), 2)
    lags = np.arange(1, n_lags + 1)
    d = np.arange(n_lags)
    column = np.ascontiguousarray(phi.T)                           # (N, B)
    products = np.zeros((n_total + 1, n_lags, phi.shape[0]))       # at m: φ_{m-1} φ_{m-1+d}
    for lag in d:
        products[1:n_total - lag + 1, lag] = column[:n_total - lag] * column[lag:]
    once = np.cumsum(products, axis=0)                             # Q_d(m) = Σ_{k<m}, at m
    twice = np.cumsum(once, axis=0)                                # R_d(m + 1), at m
    # A(d, n) = Σ_{s=1}^{N−n} [Q_d(s + n − d) − Q_d(s)]
    #         = R_d(N − d + 1) − R_d(1 + n − d) − R_d(N − n + 1)   (R_d(1) = Q_d(0) = 0);
    # R_d(m) is at index m − 1 of ``twice``; only d < n counts
    sums = np.empty((n_lags, n_lags, phi.shape[0]))                # (d, n, row)
    sums[:] = twice[n_total - d, d][:, None, :]
    sums -= twice[n_total - 1:n_total - n_lags - 1:-1].transpose(1, 0, 2)  # index N − n
    for lag in d:
        sums[lag, lag:] -= twice[1:n_lags - lag + 1, lag]
        sums[lag, :lag] = 0.0
    weights = np.where(d == 0, 1.0, 2.0 * np.cos(np.outer(FREQUENCIES, d)))  # (C, d)
    msd = (weights @ sums.reshape(n_lags, -1)).reshape(FREQUENCIES.size, n_lags, -1)
    msd /= (n_total - lags)[None, :, None]                         # (C, n, row)
    centred_lags = (lags - lags.mean())[None, :, None]
    centred_msd = msd - msd.mean(axis=1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = np.sum(centred_msd * centred_lags, axis=1) / np.sqrt(
            np.sum(centred_msd ** 2, axis=1) * np.sum(centred_lags ** 2))
    return np.median(corr, axis=0)
