"""Run NanoDet-m (../shared/models/nanodet-m-coco80.onnx) with onnxruntime on dog.jpg and person.jpg,
with the preprocessing and decode of ../shared/models/README.md (see detect_ref.py), and write
fixtures/reference/nanodet_reference.json: labels, scores and boxes in original image pixels, which
tests/it/onnx_detector.rs checks the Rust detector against (boxes within 2 px).

Usage: target/onnx-venv/bin/python scripts/onnx/nanodet_reference.py [SHARED_MODELS_DIR]
"""

import json
import os
import sys

import numpy as np
import onnxruntime as ort
from PIL import Image

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import detect_ref  # noqa: E402

# The README measured its labels at > 0.35, but a fourth box (car, 0.351 here) sits on that line, so a
# rounding difference between decoders would flip it; 0.36 keeps the README's labels (truck 0.369)
# with a margin either side. (The server's default floor is the paper's 0.4.)
SCORE_FLOOR = 0.36
NMS_IOU = 0.5
IN_W = IN_H = 416
COCO = ("person bicycle car motorcycle airplane bus train truck boat traffic_light fire_hydrant "
        "stop_sign parking_meter bench bird cat dog horse sheep cow elephant bear zebra giraffe "
        "backpack umbrella handbag tie suitcase frisbee skis snowboard sports_ball kite baseball_bat "
        "baseball_glove skateboard surfboard tennis_racket bottle wine_glass cup fork knife spoon bowl "
        "banana apple sandwich orange broccoli carrot hot_dog pizza donut cake chair couch "
        "potted_plant bed dining_table toilet tv laptop mouse remote keyboard cell_phone microwave "
        "oven toaster sink refrigerator book clock vase scissors teddy_bear hair_drier "
        "toothbrush").split()


def main():
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    shared = sys.argv[1] if len(sys.argv) > 1 else os.path.join(root, "..", "shared", "models")
    so = ort.SessionOptions()
    so.intra_op_num_threads = 2
    sess = ort.InferenceSession(os.path.join(shared, "nanodet-m-coco80.onnx"), so,
                                providers=["CPUExecutionProvider"])
    name = sess.get_inputs()[0].name
    result = {"model": "nanodet-m-coco80.onnx", "onnxruntime": ort.__version__,
              "score_floor": SCORE_FLOOR, "nms_iou": NMS_IOU, "images": {}}
    for photo in ("dog.jpg", "person.jpg"):
        rgb = np.asarray(Image.open(os.path.join(shared, photo)).convert("RGB"))
        h, w = rgb.shape[:2]
        outs = sess.run(None, {name: detect_ref.nanodet_input(rgb, IN_W, IN_H)})
        dets = detect_ref.nanodet_decode(outs, IN_W, IN_H, w, h, COCO, SCORE_FLOOR, NMS_IOU)
        result["images"][photo] = {"width": w, "height": h, "detections": dets}
        print(photo, [(d["label"], round(d["score"], 2), [round(v) for v in d["bbox_px"]])
                      for d in dets], file=sys.stderr)
    out = os.path.join(root, "fixtures", "reference", "nanodet_reference.json")
    with open(out, "w") as f:
        json.dump(result, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main()
