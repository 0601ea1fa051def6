"""Build the tiny SAM-layout models the segmentation stage's tests run (fixtures/models/), with the
PyPI `onnx` package, and the masks onnxruntime gives with them (fixtures/reference/).

The pair has the input and output names and roles of segment-anything's ONNX export (the encoder
exported separately, as users do):
- tiny_sam_encoder.onnx: `images [1,3,64,64]` (SAM-normalised RGB, the image resized so its longest
  side is 64 and padded with zeros at the bottom and right) -> `image_embeddings [1,1,16,16]`: per
  4x4 cell, the distance of its mean colour from the normalised mid-grey ground. Colour is
  "object", grey is "not object".
- tiny_sam_decoder.onnx: `image_embeddings`, `point_coords [1,N,2]`, `point_labels [1,N]`,
  `mask_input [1,1,64,64]`, `has_mask_input [1]`, `orig_im_size [2]` -> `masks [1,1,16,16]` (logits
  on the low-resolution grid over the 64x64 model frame) and `iou_predictions [1,1]`. The first two
  points are the box prompt (labels 2 and 3, top-left and bottom-right, in the model frame); a
  cell's logit is `GAIN * embedding - BIAS` inside the box and -10 outside. So the mask of a box
  around a red disc is the disc, not the box.
- tiny_sam_test.png: the test image (96x64): a red disc and a blue bar on mid-grey.
- fixtures/reference/tiny_sam_reference.json: for each prompt box, the mask's set pixels as the
  documented postprocessing gives them (`postprocess` below, mirrored by
  `perception::onnx::sam::mask_from_logits`): each image pixel's centre mapped into the model frame
  and then onto the low-resolution grid, the logit sampled bilinearly (edges clamped), set above 0.

Usage: target/onnx-venv/bin/python scripts/onnx/make_tiny_sam.py
"""

import json
import os

import numpy as np
import onnx
import onnxruntime as ort
from onnx import TensorProto, helper, numpy_helper
from PIL import Image

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
MODELS = os.path.join(ROOT, "fixtures", "models")
REFERENCE = os.path.join(ROOT, "fixtures", "reference")
SIDE = 64  # the encoder's input side
CELL = 4
GRID = SIDE // CELL
# SAM's pixel mean and standard deviation (RGB, of 255).
MEAN = np.array([123.675, 116.28, 103.53], dtype=np.float32)
STD = np.array([58.395, 57.12, 57.375], dtype=np.float32)
GREY = 128
GAIN, BIAS = 2.0, 3.0
OPSET = 13
PRODUCER = "embodied-nav-mcp scripts/onnx/make_tiny_sam.py"


def save(model, name):
    model.ir_version = 8
    onnx.checker.check_model(model)
    path = os.path.join(MODELS, name)
    onnx.save(model, path)
    return path


def encoder():
    grey = ((GREY - MEAN) / STD).reshape(1, 3, 1, 1).astype(np.float32)
    inits = [numpy_helper.from_array(grey, "grey")]
    nodes = [
        helper.make_node("AveragePool", ["images"], ["pool"], kernel_shape=[CELL, CELL],
                         strides=[CELL, CELL]),
        helper.make_node("Sub", ["pool", "grey"], ["off_grey"]),
        helper.make_node("ReduceL2", ["off_grey"], ["image_embeddings"], axes=[1], keepdims=1),
    ]
    graph = helper.make_graph(
        nodes, "tiny_sam_encoder",
        [helper.make_tensor_value_info("images", TensorProto.FLOAT, [1, 3, SIDE, SIDE])],
        [helper.make_tensor_value_info("image_embeddings", TensorProto.FLOAT, [1, 1, GRID, GRID])],
        inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)],
                              producer_name=PRODUCER)
    return save(model, "tiny_sam_encoder.onnx")


def decoder():
    centres = (np.arange(GRID, dtype=np.float32) + 0.5) * CELL
    gx = np.broadcast_to(centres[None, :], (GRID, GRID)).reshape(1, 1, GRID, GRID).copy()
    gy = np.broadcast_to(centres[:, None], (GRID, GRID)).reshape(1, 1, GRID, GRID).copy()
    inits = [
        numpy_helper.from_array(gx, "grid_x"),
        numpy_helper.from_array(gy, "grid_y"),
        numpy_helper.from_array(np.array(0, dtype=np.int64), "i0"),
        numpy_helper.from_array(np.array(1, dtype=np.int64), "i1"),
        numpy_helper.from_array(np.array(GAIN, dtype=np.float32), "gain"),
        numpy_helper.from_array(np.array(BIAS, dtype=np.float32), "bias"),
        numpy_helper.from_array(np.array(10.0, dtype=np.float32), "outside"),
        numpy_helper.from_array(np.array(1.0, dtype=np.float32), "one"),
    ]
    nodes = [
        # The box prompt: the first point is the top-left corner, the second the bottom-right.
        helper.make_node("Gather", ["point_coords", "i0"], ["tl"], axis=1),  # [1, 2]
        helper.make_node("Gather", ["point_coords", "i1"], ["br"], axis=1),
        helper.make_node("Gather", ["tl", "i0"], ["x0"], axis=1),  # [1]
        helper.make_node("Gather", ["tl", "i1"], ["y0"], axis=1),
        helper.make_node("Gather", ["br", "i0"], ["x1"], axis=1),
        helper.make_node("Gather", ["br", "i1"], ["y1"], axis=1),
        helper.make_node("Greater", ["grid_x", "x0"], ["gx0"]),
        helper.make_node("Less", ["grid_x", "x1"], ["gx1"]),
        helper.make_node("Greater", ["grid_y", "y0"], ["gy0"]),
        helper.make_node("Less", ["grid_y", "y1"], ["gy1"]),
        helper.make_node("And", ["gx0", "gx1"], ["in_x"]),
        helper.make_node("And", ["gy0", "gy1"], ["in_y"]),
        helper.make_node("And", ["in_x", "in_y"], ["inside_b"]),
        helper.make_node("Cast", ["inside_b"], ["inside"], to=TensorProto.FLOAT),
        helper.make_node("Mul", ["image_embeddings", "gain"], ["scaled"]),
        helper.make_node("Sub", ["scaled", "bias"], ["object_logit"]),
        helper.make_node("Mul", ["object_logit", "inside"], ["in_logit"]),
        helper.make_node("Sub", ["inside", "one"], ["minus_outside"]),  # 0 inside, -1 outside
        helper.make_node("Mul", ["minus_outside", "outside"], ["out_logit"]),
        helper.make_node("Add", ["in_logit", "out_logit"], ["masks"]),
        helper.make_node("ReduceMax", ["inside"], ["iou_predictions"], axes=[2, 3], keepdims=0),
    ]
    inputs = [
        helper.make_tensor_value_info("image_embeddings", TensorProto.FLOAT, [1, 1, GRID, GRID]),
        helper.make_tensor_value_info("point_coords", TensorProto.FLOAT, [1, "num_points", 2]),
        helper.make_tensor_value_info("point_labels", TensorProto.FLOAT, [1, "num_points"]),
        helper.make_tensor_value_info("mask_input", TensorProto.FLOAT, [1, 1, SIDE, SIDE]),
        helper.make_tensor_value_info("has_mask_input", TensorProto.FLOAT, [1]),
        helper.make_tensor_value_info("orig_im_size", TensorProto.FLOAT, [2]),
    ]
    outputs = [
        helper.make_tensor_value_info("masks", TensorProto.FLOAT, [1, 1, GRID, GRID]),
        helper.make_tensor_value_info("iou_predictions", TensorProto.FLOAT, [1, 1]),
    ]
    graph = helper.make_graph(nodes, "tiny_sam_decoder", inputs, outputs, inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)],
                              producer_name=PRODUCER)
    return save(model, "tiny_sam_decoder.onnx")


def test_image():
    h, w = 64, 96
    img = np.full((h, w, 3), GREY, dtype=np.uint8)
    yy, xx = np.mgrid[0:h, 0:w]
    img[(xx + 0.5 - 30) ** 2 + (yy + 0.5 - 30) ** 2 <= 16 ** 2] = [230, 20, 20]  # red disc
    img[12:52, 66:78] = [20, 20, 230]  # blue bar
    Image.fromarray(img, "RGB").save(os.path.join(MODELS, "tiny_sam_test.png"))
    return img


def encoder_input(rgb):
    """Longest side to SIDE (PIL bilinear), SAM-normalised, zero-padded bottom-right, NCHW."""
    h, w = rgb.shape[:2]
    scale = SIDE / max(h, w)
    nw, nh = int(w * scale + 0.5), int(h * scale + 0.5)
    resized = np.asarray(Image.fromarray(rgb, "RGB").resize((nw, nh), Image.BILINEAR),
                         dtype=np.float32)
    x = np.zeros((SIDE, SIDE, 3), dtype=np.float32)
    x[:nh, :nw] = (resized - MEAN) / STD
    return x.transpose(2, 0, 1)[None].copy(), scale


def postprocess(logits, box, scale, w, h):
    """Set pixels of the mask inside `box` (image pixels), from low-resolution logits over the
    SIDE x SIDE model frame: pixel centre -> model frame (x scale) -> grid (bilinear, clamped)."""
    lh, lw = logits.shape
    x0, y0 = max(int(np.floor(box[0])), 0), max(int(np.floor(box[1])), 0)
    x1, y1 = min(int(np.ceil(box[2])), w), min(int(np.ceil(box[3])), h)
    bits = []
    for y in range(y0, y1):
        row = []
        for x in range(x0, x1):
            a = (x + 0.5) * scale * lw / SIDE - 0.5
            b = (y + 0.5) * scale * lh / SIDE - 0.5
            a, b = min(max(a, 0.0), lw - 1.0), min(max(b, 0.0), lh - 1.0)
            ia, ib = int(np.floor(a)), int(np.floor(b))
            ja, jb = min(ia + 1, lw - 1), min(ib + 1, lh - 1)
            fa, fb = a - ia, b - ib
            v = ((1 - fa) * (1 - fb) * logits[ib, ia] + fa * (1 - fb) * logits[ib, ja]
                 + (1 - fa) * fb * logits[jb, ia] + fa * fb * logits[jb, ja])
            row.append(1 if v > 0.0 else 0)
        bits.append(row)
    return {"x0": x0, "y0": y0, "width": x1 - x0, "height": y1 - y0,
            "rows": ["".join(str(b) for b in r) for r in bits], "area": int(sum(map(sum, bits)))}


def main():
    os.makedirs(MODELS, exist_ok=True)
    os.makedirs(REFERENCE, exist_ok=True)
    enc = ort.InferenceSession(encoder(), providers=["CPUExecutionProvider"])
    dec = ort.InferenceSession(decoder(), providers=["CPUExecutionProvider"])
    rgb = test_image()
    h, w = rgb.shape[:2]
    x, scale = encoder_input(rgb)
    (emb,) = enc.run(None, {"images": x})
    # A box round the disc, one round the bar, one on bare grey (no object: no mask).
    boxes = [[10.0, 10.0, 50.0, 50.0], [62.0, 8.0, 82.0, 56.0], [84.0, 2.0, 95.0, 20.0]]
    ref = {"image": "tiny_sam_test.png", "onnxruntime": ort.__version__, "side": SIDE,
           "masks": []}
    for box in boxes:
        coords = (np.array(box, dtype=np.float32).reshape(1, 2, 2) * scale).astype(np.float32)
        feeds = {"image_embeddings": emb, "point_coords": coords,
                 "point_labels": np.array([[2.0, 3.0]], dtype=np.float32),
                 "mask_input": np.zeros((1, 1, SIDE, SIDE), dtype=np.float32),
                 "has_mask_input": np.zeros(1, dtype=np.float32),
                 "orig_im_size": np.array([h, w], dtype=np.float32)}
        masks, _ = dec.run(None, feeds)
        ref["masks"].append({"box": box, **postprocess(masks[0, 0], box, scale, w, h)})
    with open(os.path.join(REFERENCE, "tiny_sam_reference.json"), "w") as f:
        json.dump(ref, f, indent=1)
        f.write("\n")
    print([(m["box"], m["area"]) for m in ref["masks"]])


if __name__ == "__main__":
    main()
