"""
Overlapping Allan deviation of IMU rate channels, fed in chunks, in bounded memory.

Definitions [IEEE Std 952-1997, Annex C; IEEE Std 1554-2005]: for rate samples x_i at the
interval dt, theta_k = dt * sum_{i<k} x_i (the integrated angle or velocity, theta_0 = 0) and a
cluster time tau = m dt, the overlapping Allan variance over N samples is

    AVAR(tau) = sum_{k=0}^{N-2m} (theta_{k+2m} - 2 theta_{k+m} + theta_k)^2 / (2 tau^2 (N-2m+1))

(IEEE 952 Eq. C.8 with every start point k).  It is computed from running sums of theta
(cumulative sums), never a loop over samples:

- short clusters (m < ``fine_max``) are summed chunk by chunk, each chunk's differences
  reaching back into a tail of the last 2 fine_max theta values;
- long clusters (m a multiple of ``decimation``) use the theta values at every
  ``decimation``-th sample, kept for the whole recording: start points k on that grid only,
  at least 16 per cluster, which costs next to nothing in confidence (the overlapping
  estimator's gain saturates) and keeps 8 bytes per axis per ``decimation`` samples.

So memory is a fixed tail plus N / decimation values per axis (10 h at 400 Hz and 6 axes:
1.7 MB), whatever the chunk size.  A recording may be several segments (static stretches, or
parts split at a gap): each cluster lies within one segment; the sums are pooled.

Confidence: the relative 1-sigma error of an Allan deviation estimate from K = N/m - 1
independent cluster pairs is 1 / sqrt(2 K) [IEEE 952 Eq. C.2; El-Sheimy et al., IEEE Trans.
Instrum. Meas. 57(1), 2008, Eq. 4].  That counts non-overlapping clusters, so it is
conservative for the overlapping estimator.
"""

import dataclasses

import numpy as np


@dataclasses.dataclass
class AllanResult:
    """
    Allan deviation of a recording, with its uncertainty and the data behind it.

    tau (T,) [s]; adev (T, axes) in the rate unit of the input; rel_error (T,): relative
    1-sigma error of each adev; clusters (T,): independent cluster pairs K behind it;
    n_samples: samples used; segments: their number; dt [s].
    """

    tau: np.ndarray
    adev: np.ndarray
    rel_error: np.ndarray
    clusters: np.ndarray
    n_samples: int
    segments: int
    dt: float

    @property
    def duration(self):
        return self.n_samples * self.dt


class _Segment:
    def __init__(self, n_axes, tail_len):
        self.n = 0                        # samples so far
        self.ref = None                   # a constant taken off every sample (precision)
        self.tail = np.zeros((1, n_axes))  # theta_0 = 0 (in samples * rate units)
        self.tail_len = tail_len
        self.coarse = []                  # theta at global indices 0, D, 2D, ...


class AllanAccumulator:
    """
    Overlapping Allan deviation of ``n_axes`` rate channels sampled every ``dt`` [s].

    ``add(x)`` takes the next (n, n_axes) samples of the current segment; ``new_segment()``
    ends it (the next samples do not follow on); ``result()`` gives an `AllanResult`.
    """

    def __init__(self, dt, n_axes=6, per_decade=10, fine_max=1024, decimation=64):
        if fine_max % decimation or fine_max // decimation < 16:
            raise ValueError('fine_max must be a multiple of decimation, at least 16 times')
        self.dt, self.n_axes = float(dt), n_axes
        self.per_decade, self.fine_max, self.dec = per_decade, fine_max, decimation
        self.m_fine = np.unique(np.round(np.logspace(
            0.0, np.log10(fine_max - 1), int(np.log10(fine_max) * per_decade) + 1)).astype(int))
        self.fine_sum = np.zeros((len(self.m_fine), n_axes))
        self.fine_count = np.zeros(len(self.m_fine), dtype=np.int64)
        self.done = []                    # finished segments
        self.seg = _Segment(n_axes, 2 * fine_max)

    def new_segment(self):
        if self.seg.n:
            self.done.append(self.seg)
        self.seg = _Segment(self.n_axes, 2 * self.fine_max)

    def add(self, x):
        x = np.asarray(x, dtype=float)
        if x.ndim != 2 or x.shape[1] != self.n_axes:
            raise ValueError(f'expected (n, {self.n_axes}) samples, got {x.shape}')
        if not len(x):
            return
        seg = self.seg
        if seg.ref is None:
            seg.ref = x.mean(axis=0)
        # theta_k in samples * rate (times dt later), continued from the tail
        theta = np.cumsum(x - seg.ref, axis=0)
        theta += seg.tail[-1]
        g_first = seg.n + 1               # global index of theta[0]
        arr = np.concatenate((seg.tail, theta))
        g0 = g_first - len(seg.tail)      # global index of arr[0]
        for i, m in enumerate(self.m_fine):
            # terms ending at e (global) >= max(first new, 2m): theta_e - 2 theta_e-m + theta_e-2m
            lo = max(len(seg.tail), 2 * m - g0)
            if lo >= len(arr):
                continue
            d = arr[lo:] - 2.0 * arr[lo - m:len(arr) - m] + arr[lo - 2 * m:len(arr) - 2 * m]
            self.fine_sum[i] += np.einsum('ij,ij->j', d, d)
            self.fine_count[i] += len(d)
        # every dec-th theta for the long clusters
        first = (-g_first) % self.dec
        seg.coarse.append(theta[first::self.dec].copy())
        seg.n += len(x)
        seg.tail = arr[-seg.tail_len:].copy()

    def _coarse_sums(self, segments):
        longest = max(s.n for s in segments) if segments else 0
        m_hi = longest // 2 // self.dec
        m_lo = self.fine_max // self.dec
        if m_hi < m_lo:
            return np.zeros(0, dtype=int), np.zeros((0, self.n_axes)), np.zeros(0, dtype=int)
        n_tau = max(2, int(np.log10(m_hi / m_lo) * self.per_decade) + 1)
        m_c = np.unique(np.round(np.logspace(np.log10(m_lo), np.log10(m_hi), n_tau)).astype(int))
        sums = np.zeros((len(m_c), self.n_axes))
        counts = np.zeros(len(m_c), dtype=np.int64)
        for s in segments:
            th = np.concatenate([np.zeros((1, self.n_axes))] + s.coarse)  # theta_0 = 0
            for i, mc in enumerate(m_c):
                if 2 * mc >= len(th):
                    break
                d = th[2 * mc:] - 2.0 * th[mc:len(th) - mc] + th[:len(th) - 2 * mc]
                sums[i] += np.einsum('ij,ij->j', d, d)
                counts[i] += len(d)
        return m_c * self.dec, sums, counts

    def result(self):
        segments = self.done + ([self.seg] if self.seg.n else [])
        m_c, c_sum, c_count = self._coarse_sums(segments)
        m = np.concatenate((self.m_fine, m_c))
        sums = np.concatenate((self.fine_sum, c_sum))
        counts = np.concatenate((self.fine_count, c_count))
        keep = counts > 0
        m, sums, counts = m[keep], sums[keep], counts[keep]
        # AVAR = sum d^2 / (2 m^2 count); d in samples * rate, so no dt: rate^2 units
        avar = sums / (2.0 * (m * m * counts)[:, None])
        clusters = np.array([sum(max(s.n // mm - 1, 0) for s in segments) for mm in m])
        with np.errstate(divide='ignore'):
            rel = np.where(clusters > 0, 1.0 / np.sqrt(2.0 * np.maximum(clusters, 1)), np.inf)
        return AllanResult(tau=m * self.dt, adev=np.sqrt(avar), rel_error=rel,
                           clusters=clusters, n_samples=sum(s.n for s in segments),
                           segments=len(segments), dt=self.dt)


def allan_deviation(x, dt, **kwargs):
    """Overlapping Allan deviation of one contiguous (N, axes) array (see the module)."""
    x = np.asarray(x, dtype=float)
    if x.ndim != 2:
        raise ValueError(f'expected (N, axes) samples, got shape {x.shape}')
    acc = AllanAccumulator(dt, n_axes=x.shape[1], **kwargs)
    for k in range(0, len(x), 1 << 16):
        acc.add(x[k:k + (1 << 16)])
    return acc.result()
