"""eval_draws: K seeded selections of each evaluation window, scored once with the mean distribution."""

from __future__ import annotations

import lightning
import pytest
import torch

from fixtures_datamodule import TEST, make_dm, small_root
from radar_pyg.data.datamodule import RadarDataModule
from radar_pyg.data.draws import EvalDraws, apply_draws, draw_seed
from radar_pyg.data.transfer import move_batch
from radar_pyg.lit import PointClassifier
from radar_pyg.lit.metrics import average_draws, every_detection_once
from radar_pyg.nn import DGCNN


@pytest.fixture(scope="module")
def root(tmp_path_factory):
    return small_root(tmp_path_factory.mktemp("draws"))


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    return tmp_path_factory.mktemp("cache")


def covered(batch, g: int) -> torch.Tensor:
    kept = batch.det_index[(batch.batch == g) & batch.score_mask]
    return torch.sort(torch.cat([kept, batch.dropped_det_index[batch.dropped_pos_batch == g]])).values


def test_draw_zero_is_the_plain_selection_and_every_draw_scores_every_detection(root, cache):
    plain, dm = make_dm(root, cache), make_dm(root, cache, eval_draws=3)
    assert isinstance(dm.subsets["test"], EvalDraws) and dm.subsets["test"].num_draws == 3
    assert draw_seed(7, 0) == 7 and len({draw_seed(7, d) for d in range(3)}) == 3
    other_selection = 0
    for one, draws in zip(plain.test_dataloader(), dm.test_dataloader()):
        assert isinstance(draws, list) and len(draws) == 3
        for key in ("pos", "x", "det_index", "score_mask", "dropped_det_index"):
            assert torch.equal(draws[0][key], one[key]), key  # draw 0 = eval_draws 1, bit for bit
        for b in draws:
            assert b.pos.size(0) == 120 * b.num_graphs and b.sequence == one.sequence
            for g in range(b.num_graphs):  # each draw on its own scores every detection once
                assert torch.equal(covered(b, g), torch.arange(int(one.num_detections[g])))
        other_selection += sum(not torch.equal(d.det_index, draws[0].det_index) for d in draws[1:])
    assert other_selection > 0  # the windows hold more than 120 detections: the draws differ
    first, again = (next(iter(dm.val_dataloader())) for _ in range(2))
    assert all(torch.equal(a.det_index, b.det_index) for a, b in zip(first, again))  # seeded per window


def test_a_list_of_draws_is_scored_once_with_the_mean_distribution(root, cache):
    dm = make_dm(root, cache, eval_draws=2)
    torch.manual_seed(0)
    model = DGCNN(dm.num_features, dm.num_classes, k=4, conv_channels=(8, 8), head_channels=(8,)).eval()
    module = PointClassifier(model, num_classes=dm.num_classes, loss="ce").eval()
    draws = next(iter(dm.test_dataloader()))
    with torch.no_grad():
        each = [every_detection_once(b, module(b)) for b in draws]
        scored = module.score(draws)
    assert torch.allclose(scored.probs, (each[0].probs + each[1].probs) / 2)
    assert torch.equal(scored.pred, scored.probs.argmax(1)) and torch.equal(scored.target, each[0].target)
    assert not torch.allclose(each[0].probs, each[1].probs)  # the mean is not one draw's
    trainer = lightning.Trainer(accelerator="cpu", logger=False, enable_checkpointing=False, enable_progress_bar=False)
    result = trainer.test(module, datamodule=dm, verbose=False)[0]
    total = sum(int(b.num_detections.sum()) for b in make_dm(root, cache).test_dataloader())
    assert result["test/num_detections"] == total  # every original detection once, not once a draw
    assert len(module.test_predictions["y_pred"]) == total
    rows = trainer.predict(module, datamodule=dm)
    assert sum(len(r["y_pred"]) for r in rows) == total
    assert torch.allclose(rows[0]["probs"], scored.probs)


def test_the_draws_leave_the_window_read_as_it_was(root, cache):
    """apply_draws gives each draw a shallow copy: the package's eval transforms must neither
    write into the window's tensors nor leave attributes on it (the deep copy it replaced
    made that safe by construction)."""
    dm = make_dm(root, cache, eval_draws=3)
    windows = dm.subsets["test"].windows
    for index in range(len(windows)):
        window = windows[index]
        before = window.clone()
        draws = apply_draws(window, dm.eval_transforms)
        assert sorted(window.keys()) == sorted(before.keys())
        for key in before.keys():
            if torch.is_tensor(before[key]):
                assert torch.equal(window[key], before[key]), key
        for draw, tf in zip(draws, dm.eval_transforms):  # = each transform of its own deep copy
            alone = tf(before.clone())
            assert sorted(draw.keys()) == sorted(alone.keys())
            assert all(torch.equal(draw[k], alone[k]) for k in alone.keys() if torch.is_tensor(alone[k]))

    def tags(data):  # a plain callable, not a BaseTransform: sets an attribute of its input
        data.tag = len(getattr(data, "tags", ()))
        data.tags = [*getattr(data, "tags", ()), 1]
        return data

    window = windows[0]
    out = apply_draws(window, [tags, tags, tags])
    assert [d.tag for d in out] == [0, 0, 0] and "tags" not in window.keys()


def test_draws_of_other_detections_are_a_one_line_error(root, cache):
    dm = make_dm(root, cache)
    loader = iter(dm.test_dataloader())
    a, b = next(loader), next(loader)  # two batches of other windows
    logits = lambda batch: torch.zeros(batch.pos.size(0), dm.num_classes)  # noqa: E731
    with pytest.raises(ValueError, match=r"^scoring: draw 1 scores other detections than draw 0; [^\n]*$"):
        average_draws([every_detection_once(a, logits(a)), every_detection_once(b, logits(b))])
    with pytest.raises(ValueError, match="scoring: no draw"):
        average_draws([])


def test_bad_draw_arguments_are_one_line_errors(root, cache):
    with pytest.raises(ValueError, match="eval_draws"):
        RadarDataModule(root=str(root), eval_draws=0)
    dm = make_dm(root, cache)
    with pytest.raises(ValueError, match="at least 2 transforms"):
        EvalDraws(dm.dataset.subset(TEST), [dm.eval_transform])
    with pytest.raises(ValueError, match="without a transform"):
        EvalDraws(dm.subsets["test"], [dm.eval_transform] * 2)


def test_move_batch_moves_each_draw_and_leaves_the_lists(root, cache):
    draws = next(iter(make_dm(root, cache, eval_draws=2).test_dataloader()))
    moved = move_batch(draws, "cpu")
    assert isinstance(moved, list) and len(moved) == 2
    assert all(m is d and m.uuid is d.uuid for m, d in zip(moved, draws))
