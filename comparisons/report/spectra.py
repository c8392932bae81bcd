r"""Amplitude spectra and dominant frequencies of uniformly sampled signals.

For samples :math:`x_0..x_{N-1}` taken every :math:`\Delta t` over a whole number of
periods, the one-sided amplitude spectrum is

.. math::
    A(f_m) = \frac{2}{N}\Big|\sum_{n} (x_n - \bar x)\,e^{-2\pi i mn/N}\Big|,\qquad
    f_m = \frac{m}{N\Delta t},

so that a sinusoid :math:`a\cos(2\pi f t + \varphi)` on a bin frequency shows up as
:math:`A(f) = a`. The mean is removed first (it is reported separately).
The signals of the paper's trajectory (Eqs. 52-54) are periodic with period 2 s,
and 4 s = 4000 steps of 1 ms hold exactly two periods: drop the duplicated end
sample (t = 4 s) before calling :func:`amplitude_spectrum`, and the bins are exact
(resolution 0.25 Hz, no leakage).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def amplitude_spectrum(x: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies (Hz) and one-sided amplitudes (unit of ``x``) of ``x`` (n,) sampled every ``dt`` s."""
    x = np.asarray(x, dtype=float)
    n = x.shape[0]
    amp = 2.0 * np.abs(np.fft.rfft(x - x.mean())) / n
    if n % 2 == 0:
        amp[-1] /= 2.0  # the Nyquist bin is not doubled
    return np.fft.rfftfreq(n, dt), amp


@dataclass(frozen=True)
class Peaks:
    """The strongest spectral lines of a signal: frequencies (Hz) and amplitudes, strongest first."""

    mean: float
    frequencies: np.ndarray
    amplitudes: np.ndarray

    @property
    def dominant(self) -> float:
        """Frequency of the strongest line, Hz."""
        return float(self.frequencies[0])


def peaks(x: np.ndarray, dt: float, count: int = 3, relative_floor: float = 1e-6) -> Peaks:
    """The ``count`` strongest non-DC lines of ``x``, ignoring those below ``relative_floor``
    times the strongest (numerical noise)."""
    f, a = amplitude_spectrum(x, dt)
    f, a = f[1:], a[1:]
    order = np.argsort(a)[::-1][:count]
    keep = a[order] >= relative_floor * a[order[0]] if len(order) else np.zeros(0, bool)
    order = order[keep]
    return Peaks(float(np.mean(x)), f[order], a[order])
