"""How far the converted landmark models (cv::dnn) put the limb joints from the truth, and how
often they swap left and right, on a rendered sample shot with known truth.

    python3 tools/landmark_model/landmark_accuracy.py build/models samples/walk

Every frame is cropped around its projected true joints (as check_conversion.py does, upright and
square, so this measures the network, not the crop tracking). A frame counts as swapped when the
shoulders, hips, knees and ankles are nearer the truth with left and right exchanged; the error
is the mean over those eight points in footage pixels, with the better of the two labellings.
Prints one line per model; asserts nothing.
"""

import argparse
import json
import os
import sys

import cv2
import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from check_conversion import LANDMARK_MODELS, DnnModel, person_crop, projected_joints  # noqa: E402

# (left landmark, right landmark, left link, right link): MediaPipe's left is the person's left.
PAIRS = [
    (11, 12, "upperarm_l", "upperarm_r"),
    (23, 24, "thigh_l", "thigh_r"),
    (25, 26, "shin_l", "shin_r"),
    (27, 28, "foot_l", "foot_r"),
]


def labelling_errors(lm, m, joints):
    """Summed crop-pixel distance of the pairs to the truth: (as labelled, left/right exchanged)."""
    keep = swap = 0.0
    for a, b, la, lb in PAIRS:
        ta, tb = (m[:, :2] @ joints[l] + m[:, 2] for l in (la, lb))
        keep += np.hypot(*(lm[a, :2] - ta)) + np.hypot(*(lm[b, :2] - tb))
        swap += np.hypot(*(lm[a, :2] - tb)) + np.hypot(*(lm[b, :2] - ta))
    return keep, swap


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("models", help="folder with the .onnx files (build/models)")
    parser.add_argument("sample", help="sample folder with footage.mp4, shot.json, truth.json")
    args = parser.parse_args()
    shot = json.load(open(os.path.join(args.sample, "shot.json")))
    truth = {f["frame"]: f for f in json.load(open(os.path.join(args.sample, "truth.json")))["frames"]}
    cap = cv2.VideoCapture(os.path.join(args.sample, shot["footage"]))
    crops = []
    ok, img = cap.read()
    while ok:
        joints = projected_joints(shot, truth[shot["first_frame"] + len(crops)])
        m, crop = person_crop(img, joints)
        crops.append((crop.astype(np.float32) / 255.0, m, joints))
        ok, img = cap.read()
    for model in LANDMARK_MODELS:
        net = DnnModel(os.path.join(args.models, model + ".onnx"))
        swaps, errors = 0, []
        for x, m, joints in crops:
            keep, swap = labelling_errors(net.run(x)["Identity"].reshape(39, 5), m, joints)
            swaps += swap < keep
            errors.append(min(keep, swap) / (2 * len(PAIRS)) / m[0, 0])
        print(
            f"{model}: {len(crops)} frames, left/right swapped in {swaps}, "
            f"shoulders/hips/knees/ankles {np.mean(errors):.1f} footage px from the truth"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
