"""Evaluation: scores of a labelling against human labels, baselines and noisy copies of
motions, shared by the benches and the tests (not used at run time)."""

from core.evaluate.noise import noisy as noisy
from core.evaluate.score import TrialLabels as TrialLabels
from core.evaluate.score import hungarian_accuracy as hungarian_accuracy
from core.evaluate.score import kmeans_baseline as kmeans_baseline
from core.evaluate.score import load_labels as load_labels
from core.evaluate.score import score_trial as score_trial

__all__ = ["noisy", "TrialLabels", "hungarian_accuracy", "kmeans_baseline", "load_labels",
           "score_trial"]
