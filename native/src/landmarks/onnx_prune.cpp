// Cuts an ONNX graph down to the outputs a pass uses, on the protobuf wire format. OpenCV's DNN
// runs every layer of a network whatever outputs are asked for; BlazePose's landmark models
// also compute a segmentation mask and heatmaps, a quarter of their time (full: 46 -> 35 ms of
// CPU per crop), that the pass never reads.
#include <cstdint>
#include <set>
#include <string>
#include <vector>

#include "blazepose.hpp"

namespace kagami::blazepose {

namespace {

// One field of a protobuf message: its number, wire type and its bytes (the payload of a
// length-delimited field, else the value's own bytes), plus the whole field's span.
struct Field {
  int number = 0, wire = 0;
  size_t begin = 0, end = 0;  // the payload
  size_t field_begin = 0, field_end = 0;
};

bool read_varint(const std::string& s, size_t* pos, std::uint64_t* value) {
  *value = 0;
  for (int shift = 0; shift < 64 && *pos < s.size(); shift += 7) {
    const unsigned char byte = static_cast<unsigned char>(s[(*pos)++]);
    *value |= std::uint64_t(byte & 0x7f) << shift;
    if (!(byte & 0x80)) return true;
  }
  return false;
}

// The fields of the message s[begin, end); false when it is not valid wire format.
bool fields(const std::string& s, size_t begin, size_t end, std::vector<Field>* out) {
  out->clear();
  for (size_t pos = begin; pos < end;) {
    Field f;
    f.field_begin = pos;
    std::uint64_t key, length;
    if (!read_varint(s, &pos, &key)) return false;
    f.number = static_cast<int>(key >> 3);
    f.wire = static_cast<int>(key & 7);
    f.begin = pos;
    if (f.wire == 0) {
      if (!read_varint(s, &pos, &length)) return false;
    } else if (f.wire == 1 || f.wire == 5) {
      pos += f.wire == 1 ? 8 : 4;
    } else if (f.wire == 2) {
      if (!read_varint(s, &pos, &length) || length > end - pos) return false;
      f.begin = pos;
      pos += length;
    } else {
      return false;
    }
    if (pos > end) return false;
    f.end = f.field_end = pos;
    out->push_back(f);
  }
  return true;
}

void write_varint(std::uint64_t v, std::string* out) {
  while (v >= 0x80) {
    out->push_back(static_cast<char>((v & 0x7f) | 0x80));
    v >>= 7;
  }
  out->push_back(static_cast<char>(v));
}

void write_bytes_field(int number, const std::string& payload, std::string* out) {
  write_varint(std::uint64_t(number) << 3 | 2, out);
  write_varint(payload.size(), out);
  *out += payload;
}

// The strings of field `number` of a message (NodeProto inputs 1 / outputs 2, a name 1).
std::vector<std::string> strings(const std::string& s, const Field& message, int number) {
  std::vector<Field> fs;
  std::vector<std::string> out;
  if (!fields(s, message.begin, message.end, &fs)) return out;
  for (const Field& f : fs) {
    if (f.number == number && f.wire == 2) out.push_back(s.substr(f.begin, f.end - f.begin));
  }
  return out;
}

// Number of values of a ValueInfoProto's tensor (type 2 -> tensor_type 1 -> shape 2 -> dim 1
// -> dim_value 1); 0 when unknown.
std::uint64_t value_count(const std::string& s, const Field& info) {
  const int path[] = {2, 1, 2};
  Field at = info;
  std::vector<Field> fs;
  for (int number : path) {
    if (!fields(s, at.begin, at.end, &fs)) return 0;
    bool found = false;
    for (const Field& f : fs) {
      if (f.number == number && f.wire == 2) at = f, found = true;
    }
    if (!found) return 0;
  }
  if (!fields(s, at.begin, at.end, &fs)) return 0;
  std::uint64_t count = 1;
  for (const Field& dim : fs) {
    std::vector<Field> ds;
    if (dim.number != 1 || !fields(s, dim.begin, dim.end, &ds)) continue;
    std::uint64_t value = 0;
    for (const Field& d : ds) {
      size_t pos = d.begin;
      if (d.number == 1 && d.wire == 0) read_varint(s, &pos, &value);
    }
    if (value == 0) return 0;
    count *= value;
  }
  return count;
}

}  // namespace

std::string prune_onnx(const std::string& model, const std::vector<size_t>& sizes) {
  std::vector<Field> top, graph;
  if (!fields(model, 0, model.size(), &top)) return model;
  const Field* g = nullptr;
  for (const Field& f : top) {
    if (f.number == 7 && f.wire == 2) g = &f;  // ModelProto.graph
  }
  if (!g || !fields(model, g->begin, g->end, &graph)) return model;
  // The outputs to keep (GraphProto.output 12), by their number of values.
  std::set<std::string> needed;
  std::set<size_t> kept_outputs;
  for (size_t i = 0; i < graph.size(); ++i) {
    if (graph[i].number != 12) continue;
    const std::uint64_t count = value_count(model, graph[i]);
    for (size_t size : sizes) {
      if (count != size) continue;
      const std::vector<std::string> name = strings(model, graph[i], 1);
      if (!name.empty()) needed.insert(name[0]), kept_outputs.insert(i);
    }
  }
  if (kept_outputs.size() != sizes.size()) return model;  // not the graph expected: as it is
  // Nodes (GraphProto.node 1) from the last back: kept when they make a needed value.
  std::vector<bool> keep(graph.size(), true);
  for (size_t i = graph.size(); i-- > 0;) {
    if (graph[i].number == 12) keep[i] = kept_outputs.count(i) > 0;
    if (graph[i].number != 1) continue;
    bool used = false;
    for (const std::string& out : strings(model, graph[i], 2)) used = used || needed.count(out);
    keep[i] = used;
    if (used) {
      for (const std::string& in : strings(model, graph[i], 1)) needed.insert(in);
    }
  }
  std::string pruned_graph;
  for (size_t i = 0; i < graph.size(); ++i) {
    if (keep[i]) {
      pruned_graph.append(model, graph[i].field_begin, graph[i].field_end - graph[i].field_begin);
    }
  }
  std::string out;
  for (const Field& f : top) {
    if (&f == g) {
      write_bytes_field(7, pruned_graph, &out);
    } else {
      out.append(model, f.field_begin, f.field_end - f.field_begin);
    }
  }
  return out;
}

}  // namespace kagami::blazepose
