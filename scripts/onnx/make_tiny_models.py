"""Build the tiny YOLO-World-layout models the ONNX detector's tests run (fixtures/models/), with the
PyPI `onnx` package, and their reference outputs from onnxruntime (fixtures/reference/).

Each model sees colour: a 3x3-cell (24 px) average pool at stride 8 over a 64x64 input, then a
class score per cell that is high only where a window is filled with its colour. A test image with
a 24 px square of a colour, aligned to the cells after letterboxing, therefore yields one box, at
that square, with that colour's class. The box of every anchor is its own window (cx, cy = the
cell centre, w = h = 24), so decoding is checked against real geometry, not just shapes.

- tiny_yolo_baked.onnx: ultralytics layout with the vocabulary baked at export: input
  `images [1,3,64,64]`, output `output0 [1, 4+3, 64]`, class names in the `names` custom
  metadata exactly as ultralytics writes it (a Python dict literal).
- tiny_yolo_text.onnx: the open-vocabulary layout: inputs `images [1,3,64,64]` and
  `txt_feats [1,2,3]` (K = 2 classes per run, D = 3), output `[1, 4+2, 64]`; each class score is
  the dot product of the cell's colour (less mid-grey) with the class's L2-normalised text embedding.
  tiny_yolo_text.embeddings.json gives the embeddings of the phrases the tests use.
- tiny_unknown.onnx: a model of no detector layout (one [1,3,64,64] input, one [1,10] output).
- tiny_test.png: the test image (128x112, letterboxed to 64x64 with 4 px bands above and below).
- fixtures/reference/tiny_yolo_reference.json: the detections onnxruntime + detect_ref.py give.

Usage: target/onnx-venv/bin/python scripts/onnx/make_tiny_models.py
"""

import json
import os
import sys

import numpy as np
import onnx
import onnxruntime as ort
from onnx import TensorProto, helper, numpy_helper
from PIL import Image

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import detect_ref  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
MODELS = os.path.join(ROOT, "fixtures", "models")
REFERENCE = os.path.join(ROOT, "fixtures", "reference")
IN = 64
STRIDE = 8
GRID = IN // STRIDE
WINDOW = 3 * STRIDE
BAKED_NAMES = ["cup", "potted_plant", "book"]  # red, green, blue
# Logit = GAIN * (colour match) - BIAS: a window filled with its colour gives 16 - 12 = 4 (0.98); one
# two-thirds filled gives -1.3 (0.21), under the 0.4 floor, so a square yields one box, not a cluster.
GAIN, BIAS = 8.0, 12.0
OPSET = 13


def anchor_boxes():
    idx = np.arange(GRID * GRID)
    cx = (idx % GRID + 0.5) * STRIDE
    cy = (idx // GRID + 0.5) * STRIDE
    side = np.full(GRID * GRID, float(WINDOW))
    return np.stack([cx, cy, side, side])[None].astype(np.float32)  # [1, 4, N]


def pooled_nodes():
    """images [1,3,64,64] -> pooled [1,3,N]: the mean colour of each anchor's 24 px window."""
    return [
        helper.make_node("AveragePool", ["images"], ["pool"], kernel_shape=[WINDOW, WINDOW],
                         strides=[STRIDE, STRIDE], pads=[STRIDE] * 4, count_include_pad=1),
        helper.make_node("Reshape", ["pool", "pool_shape"], ["pooled"]),
    ]


def save(model, name):
    onnx.checker.check_model(model)
    path = os.path.join(MODELS, name)
    onnx.save(model, path)
    return path


def baked_model():
    # Colour match of class c: 2 * channel_c - other channels (1 for a pure colour, 0 for grey).
    w = (np.full((3, 3), -1.0) + 3.0 * np.eye(3)) * GAIN
    inits = [
        numpy_helper.from_array(np.array([1, 3, GRID * GRID], dtype=np.int64), "pool_shape"),
        numpy_helper.from_array(w.astype(np.float32), "class_weight"),
        numpy_helper.from_array(np.full((3, 1), -BIAS, dtype=np.float32), "class_bias"),
        numpy_helper.from_array(anchor_boxes(), "boxes"),
    ]
    nodes = pooled_nodes() + [
        helper.make_node("MatMul", ["class_weight", "pooled"], ["logit_raw"]),
        helper.make_node("Add", ["logit_raw", "class_bias"], ["logit"]),
        helper.make_node("Sigmoid", ["logit"], ["scores"]),
        helper.make_node("Concat", ["boxes", "scores"], ["output0"], axis=1),
    ]
    graph = helper.make_graph(
        nodes, "tiny_yolo_baked",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, IN, IN])],
        [helper.make_tensor_value_info("output0", TensorProto.FLOAT, [1, 4 + 3, GRID * GRID])],
        inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)],
                              producer_name="embodied-nav-mcp scripts/onnx/make_tiny_models.py")
    model.ir_version = 8
    # As ultralytics writes it: str() of a dict {index: name}.
    names = str({i: n for i, n in enumerate(BAKED_NAMES)})
    helper.set_model_props(model, {"names": names, "stride": str(STRIDE), "imgsz": str([IN, IN])})
    return save(model, "tiny_yolo_baked.onnx")


TEXT_K = 2
TEXT_D = 3
# Raw (unnormalised) embeddings, as a text encoder might give them; the detector L2-normalises.
EMBEDDINGS = {"red mug": [2.0, -1.0, -1.0], "green plant": [-1.0, 2.0, -1.0],
              "blue book": [-1.0, -1.0, 2.0], "white box": [1.0, 1.0, 1.0]}


def text_model():
    # A normalised pure-colour embedding ([2, -1, -1] / sqrt(6)) dotted with a filled window gives
    # (1 + 0.5 + 0.5) / sqrt(6) after the grey shift; this scale makes the logits the baked model's
    # (GAIN * 2 - BIAS = 4). A white window with the white embedding ([1, 1, 1] / sqrt(3)) gives
    # sqrt(3) / 2 * scale - BIAS = 5; one two-thirds filled 0.34, under the floor.
    scale = GAIN * np.sqrt(6.0)
    inits = [
        numpy_helper.from_array(np.array([1, 3, GRID * GRID], dtype=np.int64), "pool_shape"),
        numpy_helper.from_array(np.array(scale, dtype=np.float32), "scale"),
        numpy_helper.from_array(np.array(-BIAS, dtype=np.float32), "bias"),
        numpy_helper.from_array(np.array(0.5, dtype=np.float32), "mid_grey"),
        numpy_helper.from_array(anchor_boxes(), "boxes"),
    ]
    # The cell feature is its colour less mid-grey, so the grey ground (and the 114 letterbox pad)
    # matches no embedding, and a white window matches the white one.
    nodes = pooled_nodes() + [
        helper.make_node("Sub", ["pooled", "mid_grey"], ["feature"]),
        helper.make_node("MatMul", ["txt_feats", "feature"], ["dots"]),
        helper.make_node("Mul", ["dots", "scale"], ["scaled"]),
        helper.make_node("Add", ["scaled", "bias"], ["logit"]),
        helper.make_node("Sigmoid", ["logit"], ["scores"]),
        helper.make_node("Concat", ["boxes", "scores"], ["output0"], axis=1),
    ]
    graph = helper.make_graph(
        nodes, "tiny_yolo_text",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, IN, IN]),
         helper.make_tensor_value_info("txt_feats", TensorProto.FLOAT, [1, TEXT_K, TEXT_D])],
        [helper.make_tensor_value_info("output0", TensorProto.FLOAT, [1, 4 + TEXT_K, GRID * GRID])],
        inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)],
                              producer_name="embodied-nav-mcp scripts/onnx/make_tiny_models.py")
    model.ir_version = 8
    with open(os.path.join(MODELS, "tiny_yolo_text.embeddings.json"), "w") as f:
        json.dump(EMBEDDINGS, f, indent=1)
        f.write("\n")
    return save(model, "tiny_yolo_text.onnx")


def unknown_model():
    nodes = [helper.make_node("GlobalAveragePool", ["images"], ["pool"]),
             helper.make_node("Flatten", ["pool"], ["logits"])]
    graph = helper.make_graph(
        nodes, "tiny_unknown",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, IN, IN])],
        [helper.make_tensor_value_info("logits", TensorProto.FLOAT, [1, 3])])
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)])
    model.ir_version = 8
    return save(model, "tiny_unknown.onnx")


def test_image():
    """128x112, letterboxed at scale 0.5 into 64x56 with a 4 px band above and below, so the window
    of cell (column i, row j) covers x [16i - 16, 16i + 32), y [16j - 24, 16j + 24) of the image.
    Three 48 px squares on a mid-grey ground (grey matches no colour): red on cell (3, 2), blue on
    (6, 5), white on (1, 5)."""
    img = np.full((112, 128, 3), 128, dtype=np.uint8)
    img[8:56, 32:80] = [255, 0, 0]  # red -> cup / "red mug"
    img[56:104, 80:128] = [0, 0, 255]  # blue -> book / "blue book"
    img[56:104, 0:48] = [255, 255, 255]  # white -> "white box" (no baked class)
    Image.fromarray(img, "RGB").save(os.path.join(MODELS, "tiny_test.png"))
    return img


def main():
    os.makedirs(MODELS, exist_ok=True)
    os.makedirs(REFERENCE, exist_ok=True)
    baked, text = baked_model(), text_model()
    unknown_model()
    rgb = test_image()
    h, w = rgb.shape[:2]
    x, geometry = detect_ref.letterbox_input(rgb, IN, IN)
    ref = {"image": "tiny_test.png", "onnxruntime": ort.__version__, "score_floor": 0.4,
           "nms_iou": 0.5}
    out = ort.InferenceSession(baked, providers=["CPUExecutionProvider"]).run(None, {"images": x})[0]
    ref["baked"] = detect_ref.yolo_decode(out, geometry, w, h, BAKED_NAMES, 0.4, 0.5)
    # Open vocabulary: three phrases, run as two chunks of K = 2 (the second padded with zeros).
    vocab = ["blue book", "white box", "red mug"]
    sess = ort.InferenceSession(text, providers=["CPUExecutionProvider"])
    scores = []
    for start in range(0, len(vocab), TEXT_K):
        chunk = vocab[start:start + TEXT_K]
        feats = np.zeros((1, TEXT_K, TEXT_D), dtype=np.float32)
        for i, phrase in enumerate(chunk):
            e = np.array(EMBEDDINGS[phrase], dtype=np.float32)
            feats[0, i] = e / np.linalg.norm(e)
        o = sess.run(None, {"images": x, "txt_feats": feats})[0]
        boxes = o[:, :4]
        scores.append(o[:, 4:4 + len(chunk)])
    merged = np.concatenate([boxes] + scores, axis=1)
    ref["text_vocabulary"] = vocab
    ref["text"] = detect_ref.yolo_decode(merged, geometry, w, h, vocab, 0.4, 0.5)
    with open(os.path.join(REFERENCE, "tiny_yolo_reference.json"), "w") as f:
        json.dump(ref, f, indent=1)
        f.write("\n")
    print(json.dumps({k: ref[k] for k in ("baked", "text")}), file=sys.stderr)


if __name__ == "__main__":
    main()
