"""Velocity estimation: encoder quantization, causal finite differences and
Butterworth low-pass filters (orders 1 and 2, bilinear with prewarping, as
``scipy.signal.butter`` designs them)."""

from __future__ import annotations

from ._velcontact import FiniteDifference, LowPass, finite_difference, quantize

__all__ = ["FiniteDifference", "LowPass", "finite_difference", "quantize"]
