#!/usr/bin/env python3
"""Writes the PyTorch-format fixtures of tests/learning (torch_file tests) and tests/lccnet.

No PyTorch is needed (none is installed where calibench is developed): CPython's own pickle
module writes the byte streams, exactly as torch.save drives it, with stand-ins for the torch
globals the stream names. Two container formats:

  lccnet_official_tiny_legacy.tar  torch.save of torch <= 1.5 (the format of the published
                                   LCCNet checkpoints, which came from torch 1.0): magic
                                   number, protocol version and sys_info pickles, the object
                                   pickle, the storage-key pickle, then each storage as an
                                   int64 element count and its raw little-endian bytes;
  lccnet_official_tiny_zip.pth     torch.save of torch >= 1.6: a stored zip archive with
                                   archive/data.pkl, archive/data/<key> and archive/version.

Both hold what the authors' train script saves: {"epoch", "state_dict", "optimizer",
"train_loss", "test_loss"}, the state dict an OrderedDict with a _metadata attribute, its keys
those of models/LCCNet.py (use_feat_from=1, md=4, ResNet-18) at reduced widths, to keep the
files small: calibench's `tiny` preset (a 64 x 128 input) with ResNet width 1, aggregation
4/4/3/2/1 and FC widths 4/4 (the paper's are 64, 128/128/96/64/32 and 512/256), including the
modules its forward pass never uses. Element i of the
k-th tensor is ((7 i + 13 k) % 101 - 50) / 64 (running variances: ((7 i + 13 k) % 101 + 1) / 64),
exact in float32, so the tests recompute every value. fc2_rot.weight is stored transposed
(a [4, 4] view with strides (1, 4)), as a tensor view of another layout would be.

Usage: python3 make_fixtures.py OUT_DIR     (the committed files were made with Python 3.11)
"""
import collections
import io
import pickle
import struct
import sys
import types
import zipfile

# ---- stand-ins for the torch globals a torch.save stream names ----
torch = types.ModuleType("torch")
torch_utils = types.ModuleType("torch._utils")
sys.modules["torch"] = torch
sys.modules["torch._utils"] = torch_utils
torch._utils = torch_utils


def _rebuild_tensor_v2(storage, storage_offset, size, stride, requires_grad, backward_hooks):
    raise RuntimeError("stand-in only")


_rebuild_tensor_v2.__module__ = "torch._utils"
torch_utils._rebuild_tensor_v2 = _rebuild_tensor_v2


class Storage:
    fmt, size = "f", 4

    def __init__(self, key, values):
        self.key, self.values = key, values

    def raw(self):
        return struct.pack("<%d%s" % (len(self.values), self.fmt), *self.values)


class FloatStorage(Storage):
    fmt, size = "f", 4


class LongStorage(Storage):
    fmt, size = "q", 8


for cls in (FloatStorage, LongStorage):
    cls.__module__ = "torch"
    setattr(torch, cls.__name__, cls)


class Tensor:
    def __init__(self, storage, offset, size, stride):
        self.storage, self.offset, self.size, self.stride = storage, offset, size, stride

    def __reduce_ex__(self, protocol):
        return (_rebuild_tensor_v2, (self.storage, self.offset, tuple(self.size),
                                     tuple(self.stride), False, collections.OrderedDict()))


def contiguous_stride(size):
    stride, s = [], 1
    for n in reversed(size):
        stride.insert(0, s)
        s *= n
    return stride


# ---- the official LCCNet key layout at the tiny widths ----
W = 1  # ResNet width (64 in the paper network)
AGGREGATION = [4, 4, 3, 2, 1]  # 128/128/96/64/32 in the paper network
FC, HEAD = 4, 4  # 512 and 256 in the paper network


def official_layout():
    keys = []  # (name, shape, kind) kind: w (weight-like), v (running var), n (num_batches)

    def add(name, shape, kind="w"):
        keys.append((name, shape, kind))

    def bn(prefix, c):
        add(prefix + ".weight", [c])
        add(prefix + ".bias", [c])
        add(prefix + ".running_mean", [c])
        add(prefix + ".running_var", [c], "v")
        add(prefix + ".num_batches_tracked", [], "n")

    def layers(fmt, width):
        inplanes = width
        for layer in range(1, 5):
            c = width << (layer - 1)
            for b in range(2):
                p = fmt % layer + ".%d" % b
                add(p + ".conv1.weight", [c, inplanes if b == 0 else c, 3, 3])
                bn(p + ".bn1", c)
                add(p + ".conv2.weight", [c, c, 3, 3])
                bn(p + ".bn2", c)
                if b == 0 and layer > 1:
                    add(p + ".downsample.0.weight", [c, inplanes, 1, 1])
                    bn(p + ".downsample.1", c)
            inplanes = c

    # net_encoder = ResnetEncoder(18): torchvision resnet18 under .encoder
    add("net_encoder.encoder.conv1.weight", [W, 3, 7, 7])
    bn("net_encoder.encoder.bn1", W)
    layers("net_encoder.encoder.layer%d", W)
    add("net_encoder.encoder.fc.weight", [10, 8 * W])  # 1000 classes in the real file
    add("net_encoder.encoder.fc.bias", [10])
    # the from-scratch RGB branch: registered, never run with the pretrained encoder
    add("conv1_rgb.weight", [W, 3, 7, 7])
    add("conv1_rgb.bias", [W])
    layers("layer%d_rgb", W)
    # the LiDAR branch: a biased stem, no batch norm
    add("conv1_lidar.weight", [W, 1, 7, 7])
    add("conv1_lidar.bias", [W])
    layers("layer%d_lidar", W)
    od = 81
    for k, width in enumerate(AGGREGATION):
        add("conv6_%d.0.weight" % k, [width, od, 3, 3])
        add("conv6_%d.0.bias" % k, [width])
        od += width
    add("fc1.weight", [FC, od * 2 * 4])  # 1/32 of 64 x 128
    add("fc1.bias", [FC])
    add("fc1_trasl.weight", [HEAD, FC])
    add("fc1_trasl.bias", [HEAD])
    add("fc1_rot.weight", [HEAD, FC])
    add("fc1_rot.bias", [HEAD])
    add("fc2_trasl.weight", [3, HEAD])
    add("fc2_trasl.bias", [3])
    add("fc2_rot.weight", [4, HEAD])
    add("fc2_rot.bias", [4])
    return keys


def value(i, k, kind):
    if kind == "v":
        return ((7 * i + 13 * k) % 101 + 1) / 64.0
    return ((7 * i + 13 * k) % 101 - 50) / 64.0


def build():
    storages = []
    state = collections.OrderedDict()
    state._metadata = collections.OrderedDict([("", {"version": 1})])
    for k, (name, shape, kind) in enumerate(official_layout()):
        key = str(len(storages))
        if kind == "n":
            storage = LongStorage(key, [7])
            tensor = Tensor(storage, 0, [], [])
        elif name == "fc2_rot.weight":
            # stored as the transpose: element (r, c) of the [4, 4] tensor sits at c * 4 + r
            rows, cols = shape
            values = [0.0] * (rows * cols)
            for r in range(rows):
                for c in range(cols):
                    values[c * rows + r] = value(r * cols + c, k, kind)
            storage = FloatStorage(key, values)
            tensor = Tensor(storage, 0, shape, [1, rows])
        else:
            n = 1
            for d in shape:
                n *= d
            storage = FloatStorage(key, [value(i, k, kind) for i in range(n)])
            tensor = Tensor(storage, 0, shape, contiguous_stride(shape))
        storages.append(storage)
        state[name] = tensor
    # Adam state for two parameters, as optimizer.state_dict() holds it
    exp_avg = FloatStorage(str(len(storages)), [0.25] * 3)
    storages.append(exp_avg)
    optimizer = {
        "state": {140001: {"step": 12, "exp_avg": Tensor(exp_avg, 0, [3], [1]),
                           "exp_avg_sq": Tensor(exp_avg, 0, [3], [1])}},
        "param_groups": [{"lr": 3e-4, "betas": (0.9, 0.999), "eps": 1e-8,
                          "weight_decay": 5e-6, "amsgrad": False, "params": [140001, 140002]}],
    }
    top = {"epoch": 120, "state_dict": state, "optimizer": optimizer,
           "train_loss": 0.0123, "test_loss": 0.0456}
    return top, storages


def write_legacy(path, top):
    f = io.BytesIO()
    seen = {}

    class LegacyPickler(pickle.Pickler):
        def persistent_id(self, obj):
            if isinstance(obj, Storage):
                seen[obj.key] = obj
                return ("storage", type(obj), obj.key, "cpu", len(obj.values), None)
            return None

    for header in (0x1950a86a20f9469cfc6c, 1001,
                   dict(protocol_version=1001, little_endian=True,
                        type_sizes=dict(short=2, int=4, long=4))):
        pickle.dump(header, f, protocol=2)
    LegacyPickler(f, protocol=2).dump(top)
    keys = sorted(seen.keys())
    pickle.dump(keys, f, protocol=2)
    for key in keys:
        f.write(struct.pack("<q", len(seen[key].values)))
        f.write(seen[key].raw())
    with open(path, "wb") as out:
        out.write(f.getvalue())


def write_zip(path, top):
    f = io.BytesIO()
    seen = {}

    class ZipPickler(pickle.Pickler):
        def persistent_id(self, obj):
            if isinstance(obj, Storage):
                seen[obj.key] = obj
                return ("storage", type(obj), obj.key, "cpu", len(obj.values))
            return None

    ZipPickler(f, protocol=2).dump(top)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as z:
        z.writestr("archive/data.pkl", f.getvalue())
        for key in sorted(seen.keys(), key=int):
            z.writestr("archive/data/" + key, seen[key].raw())
        z.writestr("archive/version", "3\n")


if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else "."
    top, _ = build()
    write_legacy(out + "/lccnet_official_tiny_legacy.tar", top)
    write_zip(out + "/lccnet_official_tiny_zip.pth", top)
