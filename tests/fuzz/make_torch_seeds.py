#!/usr/bin/env python3
"""Small torch.save seeds for fuzz_torch_file (corpus/torch_file), both container formats, made
with tests/data/torch/make_fixtures.py's stand-ins (no PyTorch needed): a checkpoint dict with
an epoch, a state dict of a float matrix, a transposed view, a long scalar and a bias, and an
optimizer entry. The full-size fixtures of tests/data/torch are replayed too (ctest fuzz.torch_file).

Usage: python3 tests/fuzz/make_torch_seeds.py   (writes into tests/fuzz/corpus/torch_file)
"""
import collections
import os
import sys

here = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(here, "..", "data", "torch"))
import make_fixtures as mf  # noqa: E402


def small():
    s = [mf.FloatStorage("0", [0.5, -1.0, 2.0, 0.25, 3.0, -0.125]),
         mf.FloatStorage("1", [1.0, 2.0, 3.0, 4.0]),
         mf.LongStorage("2", [7]),
         mf.FloatStorage("3", [0.0, 1.5])]
    state = collections.OrderedDict()
    state._metadata = collections.OrderedDict([("", {"version": 1})])
    state["fc.weight"] = mf.Tensor(s[0], 0, [2, 3], [3, 1])
    state["fc2.weight"] = mf.Tensor(s[1], 0, [2, 2], [1, 2])
    state["bn.num_batches_tracked"] = mf.Tensor(s[2], 0, [], [])
    state["fc.bias"] = mf.Tensor(s[3], 0, [2], [1])
    top = {"epoch": 3, "state_dict": state, "optimizer": {"param_groups": [{"lr": 1e-3}]},
           "train_loss": 0.5}
    return top


if __name__ == "__main__":
    out = os.path.join(here, "corpus", "torch_file")
    os.makedirs(out, exist_ok=True)
    mf.write_legacy(os.path.join(out, "small_legacy"), small())
    mf.write_zip(os.path.join(out, "small_zip"), small())
    # the bare state dict at the top level, as torch.save(model.state_dict()) writes it
    mf.write_zip(os.path.join(out, "state_dict_only_zip"), small()["state_dict"])
