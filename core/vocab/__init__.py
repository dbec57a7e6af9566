"""Behaviour vocabularies derived from one long motion (PDBV), and the forward models of
their primitives: synthesis, prediction and classification of motion.

The use cases are :func:`core.vocab.derive.derive` (a motion to a :class:`Vocabulary`),
:func:`core.vocab.collection.derive_collection` (several motions to one), and over a
vocabulary's :class:`ForwardModels` :func:`synthesize`, :func:`predict_report` and
:func:`classify`; their parameters are declared in :mod:`core.params`.
"""

from core.vocab.collection import Collection as Collection
from core.vocab.collection import collect as collect
from core.vocab.collection import derive_collection as derive_collection
from core.vocab.derive import Derivation as Derivation
from core.vocab.derive import VocabularyLearner as VocabularyLearner
from core.vocab.derive import learner_from_params as learner_from_params
from core.vocab.export import to_motion as to_motion
from core.vocab.flow import FlowField as FlowField
from core.vocab.flow import FlowSet as FlowSet
from core.vocab.forward import ForwardModels as ForwardModels
from core.vocab.segment import Segmentation as Segmentation
from core.vocab.segment import Segmenter as Segmenter
from core.vocab.sources import SourceFile as SourceFile
from core.vocab.synthesis import PrimitiveModel as PrimitiveModel
from core.vocab.synthesis import Synthesis as Synthesis
from core.vocab.usecases import Classification as Classification
from core.vocab.usecases import PredictionReport as PredictionReport
from core.vocab.usecases import classify as classify
from core.vocab.usecases import observe as observe
from core.vocab.usecases import predict_report as predict_report
from core.vocab.usecases import synthesize as synthesize
from core.vocab.vocabulary import Behavior as Behavior
from core.vocab.vocabulary import Primitive as Primitive
from core.vocab.vocabulary import Vocabulary as Vocabulary
from core.vocab.vocabulary import labels_csv as labels_csv
from core.vocab.vocabulary import load_vocabulary as load_vocabulary
from core.vocab.windows import WindowBehaviors as WindowBehaviors
from core.vocab.windows import WindowClassifier as WindowClassifier

# The use case derive() is not re-exported: it would hide the module core.vocab.derive
# (``import core.vocab.derive as m`` would give the function). Import it from there.
__all__ = ["Collection", "collect", "derive_collection", "SourceFile", "Derivation",
           "VocabularyLearner", "learner_from_params", "to_motion",
           "FlowField", "FlowSet", "ForwardModels", "Segmentation", "Segmenter",
           "PrimitiveModel", "Synthesis", "Classification", "PredictionReport", "classify",
           "observe", "predict_report", "synthesize", "Behavior", "Primitive", "Vocabulary",
           "labels_csv", "load_vocabulary", "WindowBehaviors", "WindowClassifier"]
