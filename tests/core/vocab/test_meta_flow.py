import numpy as np
import pytest

from core.errors import ParameterError
from core.vocab.derive import VocabularyLearner
from core.vocab.forward import ForwardModels
from core.vocab.meta_flow import BehaviorFlow
from tests.utils.synthetic import repeated_behaviours


@pytest.fixture(scope="module")
def cyclic():
    motion, _ = repeated_behaviours(blocks=False)
    vocab = VocabularyLearner(method="zfunction").fit(motion).vocabulary_
    return vocab, ForwardModels().fit(vocab)


def test_one_field_performs_the_behaviours_sequence_in_order(cyclic):
    vocab, models = cyclic
    seq = list(vocab.behaviors[0].primitives)
    assert len(seq) == 3
    field = BehaviorFlow.fit(models, 0)
    lengths = [m.length for m in models.models_]
    assert field.length >= sum(lengths[p] for p in seq)
    assert np.all(np.diff(field.breaks) > 0) and field.breaks[[0, -1]].tolist() == [0, 1]
    syn = field.run(passes=2)
    assert syn.reached_end
    runs = syn.primitives[np.r_[True, syn.primitives[1:] != syn.primitives[:-1]]]
    assert list(runs) == seq * 2
    # It stays near the recorded movements: within 15% of their size of a recorded frame.
    recorded = vocab.features
    gap = [np.min(np.linalg.norm(recorded - x, axis=1)) for x in syn.values[::5]]
    size = np.linalg.norm(recorded - recorded.mean(axis=0), axis=1).mean()
    assert np.mean(gap) < 0.15 * size
    with pytest.raises(ParameterError, match="no behaviour 4; behaviours are 0 to 0"):
        BehaviorFlow.fit(models, 4)
