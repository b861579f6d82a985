"""Converts a TensorFlow Lite model of the BlazePose family to ONNX for OpenCV's DNN module.

    python3 tflite2onnx.py MODEL.tflite -o MODEL.onnx

The ONNX graph is NCHW throughout (TFLite is NHWC): the input becomes [1, 3, H, W], 4-D outputs
come out NCHW, and a tensor is put back in NHWC order only where a RESHAPE flattens it. Constants
(fp16 weights behind DEQUANTIZE, sparse weights behind DENSIFY) are folded into float32
initializers. The graph is opset 10 and passes onnx.checker; two choices are for OpenCV 4.6's
importer: RELU6 is `Clip` with min/max attributes (its importer refuses opset-11 Clip inputs),
and a half-pixel bilinear ×2 upsampling is written as nearest ×2, edge padding and a 3×3
[1/4 1/2 1/4]² depthwise convolution, which is the same arithmetic (opset 10's Resize has no
half-pixel mode and OpenCV's opset-10 Resize accepts no linear mode).
"""

import argparse
import os
import re
import sys

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import tflite_schema  # noqa: E402

OPSET = 10
NHWC_TO_NCHW_AXIS = {0: 0, 1: 2, 2: 3, 3: 1}


class ConversionError(Exception):
    pass


def densify(tensor):
    """The dense array of a sparse constant (SparsityParameters without block map): walks the
    dimensions in traversal order, expanding DENSE levels and following SPARSE_CSR segments."""
    sp = tensor.sparsity
    if sp["block_map"]:
        raise ConversionError(f"{tensor.name}: block-sparse tensors are not supported")
    order, levels = sp["traversal_order"], sp["dim_metadata"]
    pos = np.zeros(1, dtype=np.int64)  # position of each partial path in the current level
    coords = np.zeros((1, 0), dtype=np.int64)
    for level in levels:
        if level["format"] == "DENSE":
            n = level["dense_size"]
            coords = np.concatenate([np.repeat(coords, n, axis=0), np.tile(np.arange(n), len(pos))[:, None]], 1)
            pos = (pos[:, None] * n + np.arange(n)).ravel()
        else:
            seg, idx = level["segments"], level["indices"]
            counts = seg[pos + 1] - seg[pos]
            first = np.repeat(seg[pos] - (np.cumsum(counts) - counts), counts)
            pos = np.arange(counts.sum()) + first
            coords = np.concatenate([np.repeat(coords, counts, axis=0), idx[pos][:, None]], 1)
    if len(pos) != tensor.data.size:
        raise ConversionError(f"{tensor.name}: sparse index covers {len(pos)} values, buffer has {tensor.data.size}")
    dense = np.zeros(tensor.shape, dtype=tensor.data.dtype)
    axes = np.empty_like(coords)
    axes[:, order] = coords
    dense[tuple(axes.T)] = tensor.data[pos]
    return dense


def same_pads(in_size, kernel, stride, dilation):
    """TFLite SAME padding along one axis: (before, after), the odd pixel after."""
    out = -(-in_size // stride)
    total = max((out - 1) * stride + (kernel - 1) * dilation + 1 - in_size, 0)
    return total // 2, total - total // 2


class Converter:
    def __init__(self, graph):
        self.g = graph
        self.nodes, self.initializers = [], []
        self.consts = {}  # tensor index -> numpy constant (TFLite layout)
        self.padded = {}  # PAD output folded into its one convolution -> (source tensor, pads)
        self.consumers = {}
        for op in graph.operators:
            for i in op.inputs:
                self.consumers.setdefault(i, []).append(op)
        for i, t in enumerate(graph.tensors):
            if t.data is not None and t.sparsity is None:
                self.consts[i] = t.data
        self.counter = 0

    def name(self, index):
        return re.sub(r"[^A-Za-z0-9_./:-]", "_", self.g.tensors[index].name)

    def fresh(self, base):
        self.counter += 1
        return f"{base}__{self.counter}"

    def initializer(self, base, array):
        name = self.fresh(base)
        self.initializers.append(numpy_helper.from_array(np.ascontiguousarray(array), name))
        return name

    def emit(self, op_type, inputs, outputs, **attrs):
        self.nodes.append(helper.make_node(op_type, inputs, outputs, name=self.fresh(op_type), **attrs))

    def shape(self, index):
        return self.g.tensors[index].shape

    def activation(self, kind, source, output):
        """The fused activation of an op whose raw result is `source`."""
        if kind == "RELU":
            self.emit("Relu", [source], [output])
        elif kind == "RELU6":
            self.emit("Clip", [source], [output], min=0.0, max=6.0)
        elif kind == "RELU_N1_TO_1":
            self.emit("Clip", [source], [output], min=-1.0, max=1.0)
        elif kind == "TANH":
            self.emit("Tanh", [source], [output])
        else:
            raise ConversionError(f"fused activation {kind} is not supported")

    def result(self, op, onnx_op, inputs, **attrs):
        """Emits `onnx_op` for `op`'s single output, followed by its fused activation."""
        out = self.name(op.outputs[0])
        kind = op.options.get("activation")
        raw = out if kind is None else self.fresh(out + "_raw")
        self.emit(onnx_op, inputs, [raw], **attrs)
        if kind is not None:
            self.activation(kind, raw, out)

    def fold_constant(self, op):
        """DEQUANTIZE and DENSIFY of constants become float32 initializers; True if folded."""
        src = op.inputs[0]
        if op.op == "DENSIFY" and self.g.tensors[src].sparsity is not None:
            self.consts[op.outputs[0]] = densify(self.g.tensors[src])
            return True
        if op.op == "DEQUANTIZE" and src in self.consts:
            t = self.g.tensors[src]
            if t.dtype != np.float16:
                raise ConversionError(f"{t.name}: only fp16 DEQUANTIZE is supported")
            self.consts[op.outputs[0]] = self.consts[src].astype(np.float32)
            return True
        return False

    def convert(self):
        for op in self.g.operators:
            if self.fold_constant(op):
                continue
            handler = getattr(self, "op_" + op.op.lower(), None)
            if handler is None:
                raise ConversionError(f"TFLite operator {op.op} is not supported")
            handler(op)
        return self.model()

    def model(self):
        def value_info(index):
            shape = list(self.shape(index))
            if len(shape) == 4:
                shape = [shape[0], shape[3], shape[1], shape[2]]
            return helper.make_tensor_value_info(self.name(index), TensorProto.FLOAT, shape)

        graph = helper.make_graph(
            self.nodes,
            "blazepose",
            [value_info(i) for i in self.g.inputs],
            [value_info(i) for i in self.g.outputs],
            self.initializers,
        )
        model = helper.make_model(
            graph,
            opset_imports=[helper.make_opsetid("", OPSET)],
            producer_name="kagami tflite2onnx",
        )
        onnx.checker.check_model(model)
        return model

    # --- operators ------------------------------------------------------------------------

    def conv_input(self, op, kernel_hw, stride, dilation):
        """The ONNX input of a convolution and its [top, left, bottom, right] pads."""
        src = op.inputs[0]
        extra = [0, 0, 0, 0]
        if src in self.padded:
            src, extra = self.padded[src]
        _, h, w, _ = self.shape(src)
        h += extra[0] + extra[2]
        w += extra[1] + extra[3]
        if op.options["padding"] == "SAME":
            (t, b), (l, r) = (
                same_pads(h, kernel_hw[0], stride[0], dilation[0]),
                same_pads(w, kernel_hw[1], stride[1], dilation[1]),
            )
        else:
            t = b = l = r = 0
        return self.name(src), [extra[0] + t, extra[1] + l, extra[2] + b, extra[3] + r]

    def convolution(self, op, weights, group):
        o = op.options
        src, pads = self.conv_input(op, weights.shape[2:], o["stride"], o["dilation"])
        inputs = [src, self.initializer(self.name(op.outputs[0]) + "_w", weights)]
        if len(op.inputs) > 2 and op.inputs[2] >= 0:
            inputs.append(
                self.initializer(self.name(op.outputs[0]) + "_b", self.consts[op.inputs[2]].astype(np.float32))
            )
        self.result(
            op,
            "Conv",
            inputs,
            kernel_shape=list(weights.shape[2:]),
            strides=list(o["stride"]),
            dilations=list(o["dilation"]),
            pads=pads,
            group=group,
        )

    def op_conv_2d(self, op):
        w = self.consts[op.inputs[1]]  # [out, kh, kw, in]
        self.convolution(op, w.transpose(0, 3, 1, 2).astype(np.float32), 1)

    def op_depthwise_conv_2d(self, op):
        w = self.consts[op.inputs[1]]  # [1, kh, kw, in * multiplier]
        channels = self.shape(op.inputs[0])[3]
        self.convolution(op, w.transpose(3, 0, 1, 2).astype(np.float32), channels)

    def op_pad(self, op):
        pads = self.consts[op.inputs[1]].astype(np.int64)
        if pads.shape != (4, 2) or pads[0].any():
            raise ConversionError("PAD: only padding of a 4-D tensor's height, width and channels is supported")
        (t, b), (l, r), (c0, c1) = pads[1], pads[2], pads[3]
        users = self.consumers.get(op.outputs[0], [])
        if (
            not pads[3].any()
            and len(users) == 1
            and users[0].op in ("CONV_2D", "DEPTHWISE_CONV_2D")
            and op.outputs[0] not in self.g.outputs
        ):
            self.padded[op.outputs[0]] = (
                op.inputs[0],
                [int(t), int(l), int(b), int(r)],
            )  # in the conv's own pads
            return
        self.emit(
            "Pad",
            [self.name(op.inputs[0])],
            [self.name(op.outputs[0])],
            mode="constant",
            pads=[0, int(c0), int(t), int(l), 0, int(c1), int(b), int(r)],
        )

    def op_max_pool_2d(self, op):
        o = op.options
        _, h, w, _ = self.shape(op.inputs[0])
        if o["padding"] == "SAME":
            (t, b), (l, r) = same_pads(h, o["filter"][0], o["stride"][0], 1), same_pads(
                w, o["filter"][1], o["stride"][1], 1
            )
        else:
            t = b = l = r = 0
        self.result(
            op,
            "MaxPool",
            [self.name(op.inputs[0])],
            kernel_shape=list(o["filter"]),
            strides=list(o["stride"]),
            pads=[t, l, b, r],
        )

    def elementwise_operand(self, index, rank):
        """An operand of ADD/MUL: an activation as is, a constant broadcast in NCHW order."""
        if index not in self.consts:
            return self.name(index)
        c = self.consts[index].astype(np.float32)
        if rank == 4 and c.ndim >= 1 and c.size > 1:
            c = c.reshape((1,) * (4 - c.ndim) + c.shape).transpose(0, 3, 1, 2)
        return self.initializer(self.name(index), c)

    def op_add(self, op):
        rank = len(self.shape(op.outputs[0]))
        self.result(op, "Add", [self.elementwise_operand(i, rank) for i in op.inputs])

    def op_mul(self, op):
        rank = len(self.shape(op.outputs[0]))
        self.result(op, "Mul", [self.elementwise_operand(i, rank) for i in op.inputs])

    def op_logistic(self, op):
        self.emit("Sigmoid", [self.name(op.inputs[0])], [self.name(op.outputs[0])])

    def op_relu(self, op):
        self.activation("RELU", self.name(op.inputs[0]), self.name(op.outputs[0]))

    def op_relu6(self, op):
        self.activation("RELU6", self.name(op.inputs[0]), self.name(op.outputs[0]))

    def op_reshape(self, op):
        src = op.inputs[0]
        name = self.name(src)
        in_shape = self.shape(src)
        if len(in_shape) == 4 and in_shape[1] * in_shape[2] > 1:
            nhwc = self.fresh(name + "_nhwc")  # flatten in TFLite's element order
            self.emit("Transpose", [name], [nhwc], perm=[0, 2, 3, 1])
            name = nhwc
        out_shape = list(self.shape(op.outputs[0]))
        if len(out_shape) == 4:
            raise ConversionError("RESHAPE to a 4-D tensor is not supported")
        shape = self.initializer(self.name(op.outputs[0]) + "_shape", np.array(out_shape, dtype=np.int64))
        self.emit("Reshape", [name, shape], [self.name(op.outputs[0])])

    def op_concatenation(self, op):
        rank = len(self.shape(op.outputs[0]))
        axis = op.options["axis"] % rank
        if rank == 4:
            axis = NHWC_TO_NCHW_AXIS[axis]
        self.result(op, "Concat", [self.name(i) for i in op.inputs], axis=axis)

    def op_depth_to_space(self, op):
        # TFLite's channel order (block row, block column, channel) is ONNX's DCR mode.
        self.emit(
            "DepthToSpace",
            [self.name(op.inputs[0])],
            [self.name(op.outputs[0])],
            blocksize=op.options["block_size"],
        )

    def op_resize_bilinear(self, op):
        o = op.options
        _, h, w, c = self.shape(op.inputs[0])
        _, oh, ow, _ = self.shape(op.outputs[0])
        if not o["half_pixel_centers"] or o["align_corners"] or (oh, ow) != (2 * h, 2 * w):
            raise ConversionError("RESIZE_BILINEAR: only half-pixel ×2 upsampling is supported")
        base = self.name(op.outputs[0])
        scales = self.initializer(base + "_scales", np.array([1, 1, 2, 2], dtype=np.float32))
        nearest, padded = self.fresh(base + "_nearest"), self.fresh(base + "_edge")
        self.emit("Resize", [self.name(op.inputs[0]), scales], [nearest], mode="nearest")
        self.emit("Pad", [nearest], [padded], mode="edge", pads=[0, 0, 1, 1, 0, 0, 1, 1])
        taps = np.array([0.25, 0.5, 0.25], dtype=np.float32)
        kernel = np.tile(np.outer(taps, taps)[None, None], (c, 1, 1, 1))
        self.emit(
            "Conv",
            [padded, self.initializer(base + "_blend", kernel)],
            [base],
            kernel_shape=[3, 3],
            group=c,
            pads=[0, 0, 0, 0],
        )


def convert_file(src, dst):
    model = Converter(tflite_schema.read_model(src)).convert()
    tmp = dst + ".part"
    onnx.save(model, tmp)
    os.replace(tmp, dst)


def main():
    parser = argparse.ArgumentParser(description="Converts a BlazePose .tflite model to ONNX.")
    parser.add_argument("tflite")
    parser.add_argument("-o", "--output", required=True)
    args = parser.parse_args()
    try:
        convert_file(args.tflite, args.output)
    except (ConversionError, ValueError, OSError) as e:
        print(f"kagami: converting {args.tflite}: {e}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
