"""Reads a TensorFlow Lite flatbuffer (.tflite) into plain Python objects.

The accessors follow the public TFLite schema (schema.fbs): each table field is addressed by its
index in the schema, so only the fields the pose models use are read. Tensors come back with their
constant data as numpy arrays; operators with their builtin name and the options they carry.
"""

from dataclasses import dataclass, field

import flatbuffers.encode
import flatbuffers.number_types as nt
import flatbuffers.packer
import numpy as np
from flatbuffers.table import Table

# BuiltinOperator codes of the operators the converter knows (schema.fbs enum BuiltinOperator).
BUILTIN_NAMES = {
    0: "ADD", 1: "AVERAGE_POOL_2D", 2: "CONCATENATION", 3: "CONV_2D", 4: "DEPTHWISE_CONV_2D",
    5: "DEPTH_TO_SPACE", 6: "DEQUANTIZE", 9: "FULLY_CONNECTED", 14: "LOGISTIC",
    17: "MAX_POOL_2D", 18: "MUL", 19: "RELU", 21: "RELU6", 22: "RESHAPE", 23: "RESIZE_BILINEAR",
    28: "TANH", 34: "PAD", 39: "TRANSPOSE", 41: "SUB", 54: "PRELU", 55: "MAXIMUM", 57: "MINIMUM",
    124: "DENSIFY",
}
# TensorType enum: element type of a tensor's buffer.
TENSOR_TYPES = {0: np.float32, 1: np.float16, 2: np.int32, 3: np.uint8, 4: np.int64, 9: np.int8}
# ActivationFunctionType enum, fused into convolutions, pools and element-wise ops.
ACTIVATIONS = {0: None, 1: "RELU", 2: "RELU_N1_TO_1", 3: "RELU6", 4: "TANH"}
PADDINGS = {0: "SAME", 1: "VALID"}


class _Node:
    """One flatbuffer table, its fields addressed by schema index."""

    def __init__(self, buf, pos):
        self.t = Table(buf, pos)

    def _offset(self, index):
        return self.t.Offset(4 + 2 * index)

    def scalar(self, index, flags, default=0):
        o = self._offset(index)
        return self.t.Get(flags, self.t.Pos + o) if o else default

    def string(self, index):
        o = self._offset(index)
        return self.t.String(self.t.Pos + o).decode("utf-8") if o else ""

    def numbers(self, index, flags):
        o = self._offset(index)
        if not o:
            return np.zeros(0, dtype=flags.name)
        return self.t.GetVectorAsNumpy(flags, o)

    def table(self, index):
        o = self._offset(index)
        return _Node(self.t.Bytes, self.t.Indirect(self.t.Pos + o)) if o else None

    def tables(self, index):
        o = self._offset(index)
        if not o:
            return []
        start, count = self.t.Vector(o), self.t.VectorLen(o)
        return [_Node(self.t.Bytes, self.t.Indirect(start + 4 * i)) for i in range(count)]


@dataclass
class Tensor:
    name: str
    shape: tuple
    dtype: type
    data: np.ndarray = None  # constant contents, shaped; None for activations
    sparsity: dict = None  # SparsityParameters of a sparse constant (see read_sparsity)


@dataclass
class Operator:
    op: str
    inputs: list
    outputs: list
    options: dict = field(default_factory=dict)


@dataclass
class Graph:
    tensors: list
    operators: list
    inputs: list
    outputs: list


def read_sparsity(node):
    """SparsityParameters: traversal_order, block_map, and per dimension its format (DENSE or
    SPARSE_CSR) with dense_size or the CSR segments and indices."""
    dims = []
    index_flags = {1: nt.Int32Flags, 2: nt.Uint16Flags, 3: nt.Uint8Flags}
    for d in node.tables(2):
        fmt = d.scalar(0, nt.Int8Flags)
        entry = {"format": "DENSE" if fmt == 0 else "SPARSE_CSR", "dense_size": d.scalar(1, nt.Int32Flags)}
        if fmt == 1:
            for name, type_index, value_index in (("segments", 2, 3), ("indices", 4, 5)):
                kind = d.scalar(type_index, nt.Uint8Flags)
                if kind not in index_flags:
                    raise ValueError(f"sparse tensor: unknown index vector type {kind}")
                entry[name] = d.table(value_index).numbers(0, index_flags[kind]).astype(np.int64)
        dims.append(entry)
    return {
        "traversal_order": node.numbers(0, nt.Int32Flags).tolist(),
        "block_map": node.numbers(1, nt.Int32Flags).tolist(),
        "dim_metadata": dims,
    }


def _read_tensor(node, buffers):
    shape = tuple(int(s) for s in node.numbers(0, nt.Int32Flags))
    type_code = node.scalar(1, nt.Int8Flags)
    if type_code not in TENSOR_TYPES:
        raise ValueError(f"tensor type {type_code} is not supported")
    dtype = TENSOR_TYPES[type_code]
    name = node.string(3)
    sparsity_node = node.table(6)
    raw = buffers[node.scalar(2, nt.Uint32Flags)]
    data = None
    if raw is not None and raw.size:
        data = np.frombuffer(raw.tobytes(), dtype=dtype)
        if sparsity_node is None:
            data = data.reshape(shape)
    sparsity = read_sparsity(sparsity_node) if sparsity_node is not None else None
    return Tensor(name, shape, dtype, data, sparsity)


def _read_options(op, node):
    """The builtin options table of one operator, decoded by the operator's kind."""
    if node is None:
        return {}
    i32, i8, b = nt.Int32Flags, nt.Int8Flags, nt.BoolFlags
    if op == "CONV_2D":
        return {"padding": PADDINGS[node.scalar(0, i8)], "stride": (node.scalar(2, i32), node.scalar(1, i32)),
                "activation": ACTIVATIONS[node.scalar(3, i8)],
                "dilation": (node.scalar(5, i32, 1), node.scalar(4, i32, 1))}
    if op == "DEPTHWISE_CONV_2D":
        return {"padding": PADDINGS[node.scalar(0, i8)], "stride": (node.scalar(2, i32), node.scalar(1, i32)),
                "depth_multiplier": node.scalar(3, i32), "activation": ACTIVATIONS[node.scalar(4, i8)],
                "dilation": (node.scalar(6, i32, 1), node.scalar(5, i32, 1))}
    if op in ("MAX_POOL_2D", "AVERAGE_POOL_2D"):
        return {"padding": PADDINGS[node.scalar(0, i8)], "stride": (node.scalar(2, i32), node.scalar(1, i32)),
                "filter": (node.scalar(4, i32), node.scalar(3, i32)), "activation": ACTIVATIONS[node.scalar(5, i8)]}
    if op in ("ADD", "MUL", "SUB"):
        return {"activation": ACTIVATIONS[node.scalar(0, i8)]}
    if op == "CONCATENATION":
        return {"axis": node.scalar(0, i32), "activation": ACTIVATIONS[node.scalar(1, i8)]}
    if op == "RESHAPE":
        return {"new_shape": node.numbers(0, i32).tolist()}
    if op == "RESIZE_BILINEAR":
        return {"align_corners": bool(node.scalar(2, b)), "half_pixel_centers": bool(node.scalar(3, b))}
    if op == "DEPTH_TO_SPACE":
        return {"block_size": node.scalar(0, i32)}
    if op == "FULLY_CONNECTED":
        return {"activation": ACTIVATIONS[node.scalar(0, i8)], "keep_num_dims": bool(node.scalar(2, b))}
    return {}


def read_model(path):
    """Subgraph 0 of the .tflite file at `path` as a Graph."""
    with open(path, "rb") as f:
        buf = bytearray(f.read())
    if buf[4:8] != b"TFL3":
        raise ValueError(f"{path}: not a TensorFlow Lite flatbuffer (no TFL3 identifier)")
    model = _Node(buf, flatbuffers.encode.Get(flatbuffers.packer.uoffset, buf, 0))
    codes = []
    for oc in model.tables(1):
        # builtin_code (field 3) replaced the byte-wide deprecated_builtin_code (field 0) at 127.
        codes.append(max(oc.scalar(0, nt.Int8Flags), oc.scalar(3, nt.Int32Flags)))
    buffers = []
    for bnode in model.tables(4):
        if bnode.scalar(1, nt.Uint64Flags):
            raise ValueError(f"{path}: buffers stored outside the flatbuffer are not supported")
        buffers.append(bnode.numbers(0, nt.Uint8Flags))
    subgraphs = model.tables(2)
    if len(subgraphs) != 1:
        raise ValueError(f"{path}: {len(subgraphs)} subgraphs; one is supported")
    sg = subgraphs[0]
    tensors = [_read_tensor(t, buffers) for t in sg.tables(0)]
    operators = []
    for onode in sg.tables(3):
        code = codes[onode.scalar(0, nt.Uint32Flags)]
        op = BUILTIN_NAMES.get(code, f"BUILTIN_{code}")
        operators.append(Operator(op, onode.numbers(1, nt.Int32Flags).tolist(),
                                  onode.numbers(2, nt.Int32Flags).tolist(), _read_options(op, onode.table(4))))
    return Graph(tensors, operators, sg.numbers(1, nt.Int32Flags).tolist(), sg.numbers(2, nt.Int32Flags).tolist())
