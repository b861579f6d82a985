"""Checks the converted BlazePose models against the original TFLite ones on real frames.

Not part of the build: it needs a TFLite runtime, installed once into a throwaway environment
(docs/landmarks.md), and OpenCV's DNN from Debian's python3-opencv (the same libopencv_dnn the
C++ code links):

    python3 -m venv --system-site-packages /tmp/tfl
    /tmp/tfl/bin/pip install tflite-runtime==2.14.0
    /tmp/tfl/bin/python tools/landmark_model/check_conversion.py build/models samples/walk

For every model it prints the largest and mean absolute difference of each output between the
TFLite interpreter and cv::dnn on the ONNX file, over crops of the person in several frames of
the shot (squares around the projected true joints), and cv::dnn's time per crop at one and two
threads. With --write-test-data DIR it stores one crop (PNG) and the reference run's landmarks
for the committed test (native/tests/test_landmark_model.cpp).
"""

import argparse
import json
import os
import sys
import time

import cv2
import numpy as np

LANDMARK_MODELS = ("pose_landmark_lite", "pose_landmark_full", "pose_landmark_heavy")
# MediaPipe's landmark index of the joints the rig also has: (landmark, link whose joint it is).
JOINT_LANDMARKS = {
    23: "thigh_l",
    24: "thigh_r",
    25: "shin_l",
    26: "shin_r",
    27: "foot_l",
    28: "foot_r",
    11: "upperarm_l",
    12: "upperarm_r",
    13: "forearm_l",
    14: "forearm_r",
    15: "hand_l",
    16: "hand_r",
}


def projected_joints(shot, truth_frame):
    cam = shot["camera"]
    k = np.array([[cam["fx"], 0, cam["cx"]], [0, cam["fy"], cam["cy"]], [0, 0, 1]])
    w2c = np.array(cam["world_to_camera"])
    out = {}
    for name, p in truth_frame["joints"].items():
        c = w2c @ np.array([*p, 1.0])
        uvw = k @ c[:3]
        out[name] = uvw[:2] / uvw[2]
    return out


def person_crop(frame_bgr, joints, size=256):
    """A square crop around the joints (1.6 × their extent), as an affine map and RGB image."""
    pts = np.array(list(joints.values()))
    centre = (pts.min(0) + pts.max(0)) / 2
    side = 1.6 * (pts.max(0) - pts.min(0)).max()
    scale = size / side
    m = np.array([[scale, 0, size / 2 - scale * centre[0]], [0, scale, size / 2 - scale * centre[1]]])
    crop = cv2.warpAffine(frame_bgr, m, (size, size), flags=cv2.INTER_LINEAR, borderValue=(0, 0, 0))
    return m, cv2.cvtColor(crop, cv2.COLOR_BGR2RGB)


def letterbox(frame_bgr, size=224):
    h, w = frame_bgr.shape[:2]
    scale = size / max(h, w)
    m = np.array([[scale, 0, (size - scale * w) / 2], [0, scale, (size - scale * h) / 2]])
    img = cv2.warpAffine(frame_bgr, m, (size, size), flags=cv2.INTER_LINEAR, borderValue=(0, 0, 0))
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)


class TfliteModel:
    def __init__(self, path):
        from tflite_runtime.interpreter import Interpreter  # only this check needs it

        self.it = Interpreter(model_path=path, num_threads=2)
        self.it.allocate_tensors()
        self.outputs = {d["name"]: d["index"] for d in self.it.get_output_details()}

    def run(self, nhwc):
        self.it.set_tensor(self.it.get_input_details()[0]["index"], nhwc[None].astype(np.float32))
        self.it.invoke()
        return {n: self.it.get_tensor(i).copy() for n, i in self.outputs.items()}


class DnnModel:
    def __init__(self, path):
        self.net = cv2.dnn.readNetFromONNX(path)
        self.outputs = self.net.getUnconnectedOutLayersNames()

    def run(self, nhwc):
        self.net.setInput(np.ascontiguousarray(nhwc.transpose(2, 0, 1)[None], dtype=np.float32))
        values = self.net.forward(self.outputs)
        out = {}
        for name, v in zip(self.outputs, values):
            out[name] = v.transpose(0, 2, 3, 1) if v.ndim == 4 else v  # back to TFLite's NHWC
        return out


def compare(name, tfl, dnn, inputs):
    diffs = {}
    for x in inputs:
        a, b = tfl.run(x), dnn.run(x)
        for k in a:
            d = np.abs(a[k].reshape(-1) - b[k].reshape(-1))
            diffs.setdefault(k, []).append((d.max(), d.mean(), np.abs(a[k]).max()))
    for k, rows in sorted(diffs.items()):
        rows = np.array(rows)
        print(
            f"{name:22s} {k:11s} max|diff| {rows[:, 0].max():.3g}"
            f"  mean|diff| {rows[:, 1].mean():.3g}"
            f"  (max|value| {rows[:, 2].max():.3g})"
        )


def speed(path, x, threads, repeats=20):
    cv2.setNumThreads(threads)
    net = DnnModel(path)
    net.run(x)
    start = time.perf_counter()
    for _ in range(repeats):
        net.run(x)
    return (time.perf_counter() - start) / repeats * 1000


def landmark_errors(lm, m, joints):
    """Pixel distance in the crop between each mapped landmark and its projected true joint."""
    errors = {}
    for idx, link in JOINT_LANDMARKS.items():
        truth = m[:, :2] @ joints[link] + m[:, 2]
        errors[idx] = float(np.hypot(*(lm[idx, :2] - truth)))
    return errors


def detector_reference(crop_rgb, tfl_detector, count=5):
    """The detector's strongest anchors on the crop resized to 224x224 (as cv::dnn's
    blobFromImage resizes it): index, score logit and the 12 box/keypoint values of each."""
    x = cv2.resize(crop_rgb, (224, 224), interpolation=cv2.INTER_LINEAR).astype(np.float32)
    out = tfl_detector.run(x / 127.5 - 1.0)
    scores = out["Identity_1"].reshape(-1)
    best = np.argsort(-scores)[:count]
    boxes = out["Identity"].reshape(-1, 12)
    return [
        {
            "anchor": int(i),
            "score_logit": round(float(scores[i]), 4),
            "values": [round(float(v), 4) for v in boxes[i]],
        }
        for i in best
    ]


def write_test_data(out_dir, crop_rgb, m, joints, tfl_full, tfl_detector):
    ref = tfl_full.run(crop_rgb.astype(np.float32) / 255.0)
    lm = ref["Identity"].reshape(39, 5)
    crop_joints = {l: (m[:, :2] @ joints[l] + m[:, 2]).tolist() for l in JOINT_LANDMARKS.values()}
    os.makedirs(out_dir, exist_ok=True)
    cv2.imwrite(os.path.join(out_dir, "walk_crop.png"), cv2.cvtColor(crop_rgb, cv2.COLOR_RGB2BGR))
    doc = {
        "source": "samples/walk/footage.mp4 frame 40 (1-based), 256x256 around the true joints",
        "reference": "pose_landmark_full.tflite and pose_detection.tflite, TFLite interpreter",
        "landmarks": [[round(float(v), 4) for v in row] for row in lm[:33]],
        "pose_score": float(ref["Identity_1"].reshape(-1)[0]),
        "world_landmarks": [[round(float(v), 5) for v in row] for row in ref["Identity_4"].reshape(39, 3)[:33]],
        "true_joints_in_crop": crop_joints,
        "frame_to_crop": m.tolist(),
        "detector": detector_reference(crop_rgb, tfl_detector),
    }
    with open(os.path.join(out_dir, "walk_crop.json"), "w") as f:
        json.dump(doc, f, indent=1)


def main():
    parser = argparse.ArgumentParser(description="TFLite against cv::dnn on the converted models")
    parser.add_argument("models", help="folder with tflite/*.tflite and *.onnx (build/models)")
    parser.add_argument("sample", help="sample folder with footage.mp4, shot.json, truth.json")
    parser.add_argument("--frames", default="1,10,20,30,40,50,60,70")
    parser.add_argument("--only", help="comma-separated model names (default: all four)")
    parser.add_argument("--write-test-data", metavar="DIR")
    args = parser.parse_args()
    shot = json.load(open(os.path.join(args.sample, "shot.json")))
    truth = {f["frame"]: f for f in json.load(open(os.path.join(args.sample, "truth.json")))["frames"]}
    cap = cv2.VideoCapture(os.path.join(args.sample, "footage.mp4"))
    frames = {}
    n = shot["first_frame"]
    ok, img = cap.read()
    while ok:
        frames[n] = img
        n += 1
        ok, img = cap.read()
    wanted = [int(f) for f in args.frames.split(",")]
    crops, boxes = [], []
    for f in wanted:
        j = projected_joints(shot, truth[f])
        m, crop = person_crop(frames[f], j)
        crops.append((crop.astype(np.float32) / 255.0, m, j))
        boxes.append(letterbox(frames[f]).astype(np.float32) / 127.5 - 1.0)
    for model in args.only.split(",") if args.only else LANDMARK_MODELS + ("pose_detection",):
        tfl = TfliteModel(os.path.join(args.models, "tflite", model + ".tflite"))
        onnx_path = os.path.join(args.models, model + ".onnx")
        inputs = boxes if model == "pose_detection" else [c[0] for c in crops]
        compare(model, tfl, DnnModel(onnx_path), inputs)
        times = [speed(onnx_path, inputs[0], t) for t in (1, 2)]
        print(f"{model:22s} cv::dnn {times[0]:.1f} ms per input at 1 thread, {times[1]:.1f} ms at 2")
        if model != "pose_detection":
            dnn = DnnModel(onnx_path)
            errs = [landmark_errors(dnn.run(x)["Identity"].reshape(39, 5), m, j) for x, m, j in crops]
            legs = np.mean([[e[i] for i in (23, 24, 25, 26, 27, 28)] for e in errs])
            arms = np.mean([[e[i] for i in (11, 12, 13, 14, 15, 16)] for e in errs])
            print(
                f"{model:22s} mean px in the crop to the true joint: hips/knees/ankles {legs:.1f}, "
                f"shoulders/elbows/wrists {arms:.1f}"
            )
    if args.write_test_data:
        i = wanted.index(40)
        m, crop = person_crop(frames[40], crops[i][2])
        write_test_data(
            args.write_test_data,
            crop,
            m,
            crops[i][2],
            TfliteModel(os.path.join(args.models, "tflite", "pose_landmark_full.tflite")),
            TfliteModel(os.path.join(args.models, "tflite", "pose_detection.tflite")),
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
