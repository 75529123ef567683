"""Task outcome prediction: segmentation, HMM alignment, per-state classifiers, online detector."""

from predictor.alignment import ANCHORS, LeftRightHMM
from predictor.baselines import OracleBaseline, PrefixLikelihoodBaseline
from predictor.defaults import ALERTING_FLIP, DEFAULT_MODEL_COMMANDS, default_model_path
from predictor.detectors import DEFAULT_DETECTOR_KINDS, DETECTOR_KINDS, DetectorParams, state_training_set
from predictor.evaluation import PAPER_TABLE_I, Evaluation, MethodResult, cross_validate, metrics
from predictor.fast_trees import FastForest, FastGaussianNB, FastTree, fast_evaluator
from predictor.features import (
    FEATURE_NAMES,
    CausalFeatureFilter,
    causal_savgol_coefficients,
    segment_features,
)
from predictor.online import DetectorSpec, OnlineDetector, eq10_scores, first_trigger, time_weights
from predictor.persistence import load_detector, load_model_card, model_card, save_model
from predictor.report import write_report
from predictor.segmentation import FAILURE_EVENTS, SegmentRecord, extract_segments
from predictor.separability import Separability, choose_states, state_separability
from predictor.training import OutcomePredictor

__all__ = [
    "ALERTING_FLIP",
    "ANCHORS",
    "DEFAULT_DETECTOR_KINDS",
    "DEFAULT_MODEL_COMMANDS",
    "DETECTOR_KINDS",
    "FAILURE_EVENTS",
    "FEATURE_NAMES",
    "PAPER_TABLE_I",
    "CausalFeatureFilter",
    "DetectorParams",
    "DetectorSpec",
    "Evaluation",
    "FastForest",
    "FastGaussianNB",
    "FastTree",
    "LeftRightHMM",
    "MethodResult",
    "OnlineDetector",
    "OracleBaseline",
    "OutcomePredictor",
    "PrefixLikelihoodBaseline",
    "SegmentRecord",
    "Separability",
    "causal_savgol_coefficients",
    "choose_states",
    "cross_validate",
    "default_model_path",
    "eq10_scores",
    "extract_segments",
    "fast_evaluator",
    "first_trigger",
    "load_detector",
    "load_model_card",
    "metrics",
    "model_card",
    "save_model",
    "segment_features",
    "state_separability",
    "state_training_set",
    "time_weights",
    "write_report",
]
