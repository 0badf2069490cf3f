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
They take n up to N/10 for N in the thousands. A strobe record is often 100 periods, so
n runs here up to N/2 for short records, at most SHORT_LAGS, and N/10 beyond
(:func:`lag_count`): with N = 100, a resonance then spans a c-interval of about π/50
instead of π/10, and the median discards it. ``tests/analysis/test_quasi_periodic.py`` pins what
this gives on sequences of known nature.

A sequence longer than :data:`WINDOW` is cut into the fewest windows of equal length, at
most WINDOW each, that cover its end, and K is the median of the windows' K (each window
tested as a sequence of its own): the memory and time of the test then grow no faster
than N, however long the record, where the lag sums of one sequence take N²/10 numbers.
"""

from __future__ import annotations

import numpy as np

#: Number of frequencies c, drawn once in (π/5, 4π/5) with a fixed seed, so that a point's
#: K does not depend on the batch it runs in.
N_FREQUENCIES = 64
FREQUENCIES = np.sort(np.random.default_rng(2009).uniform(np.pi / 5, 4 * np.pi / 5,
                                                          N_FREQUENCIES))
#: Lags of M_c(n) of a short record: up to N/2, but at most this many (lag_count).
SHORT_LAGS = 50
#: Shortest sequence the test is run on.
MIN_LENGTH = 20
#: K above this is chaos (Gottwald & Melbourne's convention: K → 1 chaos, K → 0 regular).
K_CHAOS = 0.5
#: Band periods looked for (:func:`band_period`), and the share of the best one's
#: explained variance that a smaller period must reach to be taken.
MAX_BANDS = 6
BAND_SHARE = 0.9
#: Memory of one vectorised batch of sequences, at most (about 0.3 MB per sequence at
#: N = 100, 2.5 MB at N = 1000; batch_rows), and its rows at most. The running sums are
#: bound by memory traffic and a batch's Python steps by their number: 32 rows a batch
#: (a few MB, near the cache) test 6000 sequences of N = 100 in 0.21 s, against 0.31 s
#: at 16 rows and 0.65 s at 48. K is the same to rounding (the matrix product's order may
#: change with the batch: on a 64×64 map one K of 1514 moved by 1e-16, no code; from 16
#: to 32 rows no bit of 6000 K moved).
BATCH_BYTES = 64 * 2**20
BATCH = 32
#: The longest sequence tested whole: its lag sums take about 60 MiB (batch_rows); a
#: longer one is cut into windows of at most this length (window_count). Gottwald and
#: Melbourne's own examples run on N of a few thousand.
WINDOW = 5000


def zero_one_k(series: np.ndarray) -> np.ndarray:
    """K of the 0-1 test for each row of ``series`` (P, N): the median over the
    frequencies c of the correlation between n and M_c(n), n = 1 … lag_count(N).

    NaN for a row that has a non-finite value, is constant, or is shorter than MIN_LENGTH.
    """
    series = np.asarray(series, dtype=np.float64)
    if series.ndim != 2:
        raise ValueError(f"series must be (P, N), got shape {series.shape}")
    k = np.full(series.shape[0], np.nan)
    n_total = series.shape[1]
    if n_total < MIN_LENGTH:
        return k
    windows = window_count(n_total)
    if windows > 1:  # the median of the windows' K (NaN where one of them is)
        size = n_total // windows
        return np.median([zero_one_k(series[:, n_total - (w + 1) * size:n_total - w * size])
                          for w in range(windows)], axis=0)
    finite = np.all(np.isfinite(series), axis=1)
    rows = np.nonzero(finite)[0]
    rows = rows[np.ptp(series[rows], axis=1) > 0]
    step = batch_rows(n_total)
    for start in range(0, rows.size, step):
        take = rows[start:start + step]
        k[take] = _median_correlation(without_bands(series[take]))
    return k


def window_count(n_total: int) -> int:
    """The windows a sequence of ``n_total`` is cut into: the fewest of at most WINDOW."""
    return max(1, -(-n_total // WINDOW))


def lag_count(n_total: int) -> int:
    """The largest lag n of M_c(n) for a sequence of ``n_total``: N/2 up to SHORT_LAGS,
    and Gottwald & Melbourne's N/10 for long records."""
    return max(min(n_total // 2, SHORT_LAGS), n_total // 10, 2)


def batch_rows(n_total: int) -> int:
    """Sequences per batch: at most BATCH, and within BATCH_BYTES (the running sums of
    the lag products take 3·N·L numbers a sequence, M_c(n) 2·C·L)."""
    lags = lag_count(n_total)
    per_row = 8 * (3 * (n_total + 1) * lags + lags * lags + 2 * N_FREQUENCIES * lags)
    return int(max(1, min(BATCH, BATCH_BYTES // per_row)))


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

    M_c(n) is the mean over j = 1 … N − n of |P_c(j + n) − P_c(j)|², the sum of
    φ_k exp(ikc) over the window k = j + 1 … j + n (Gottwald & Melbourne's j, which leaves
    φ_1 out of every window): the mean over those N − n windows of
    |Σ_k φ_k exp(ikc)|² = Σ_d w_d(c) A_s(d, n), with w_0 = 1, w_d = 2 cos(dc), and
    A_s(d, n) the window's sum of the lag products φ_k φ_{k+d}. Their sum over s does not
    depend on c: it comes from two running sums of the lag products, and all c at once
    from one matrix product, in real arithmetic. Arrays run (position, lag, row), so that
    the running sums add whole contiguous planes.
    """
    n_total = phi.shape[1]
    n_lags = lag_count(n_total)
    lags = np.arange(1, n_lags + 1)
    d = np.arange(n_lags)
    column = np.ascontiguousarray(phi.T)                           # (N, B)
    products = np.zeros((n_total + 1, n_lags, phi.shape[0]))       # at m: φ_{m-1} φ_{m-1+d}
    for lag in d:
        products[1:n_total - lag + 1, lag] = column[:n_total - lag] * column[lag:]
    once = _running_sum(products)                                  # Q_d(m) = Σ_{k<m}, at m
    twice = _running_sum(once)                                     # R_d(m + 1), at m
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


def _running_sum(a: np.ndarray) -> np.ndarray:
    """np.cumsum(a, axis=0), the same sums in the same order: one whole plane added at a
    time (twice as fast here as cumsum's walk down each column)."""
    out = a.copy()
    for m in range(1, out.shape[0]):
        np.add(out[m - 1], out[m], out=out[m])
    return out
