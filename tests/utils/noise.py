"""Noisy copies of real motions, standing in for a capture's error."""

from core.evaluate.noise import noisy


def noisy_30fps(motion, seed, sigma, correlated=0.0):
    """Every 4th frame (30 fps), ``sigma`` rad of noise on every angle but the root's:
    white, or smoothed over ``correlated`` frames and scaled back to ``sigma``
    (:func:`core.evaluate.noise.noisy`, as the benches make them)."""
    return noisy(motion, seed, 4, sigma, correlated)
