"""Reference preprocessing and decoding for the ONNX detector (src/perception/onnx/), in numpy.

The Rust detector and these functions implement the same definitions, so that the fixtures the
scripts here write (fixtures/reference/*.json) check the Rust decode against an independent
onnxruntime run:
- resize: PIL's bilinear resample (a triangle filter widened by the scale factor when shrinking,
  i.e. antialiased; plain bilinear when enlarging), which gives the README's canonical NanoDet
  scores (bicycle 0.68, dog 0.47, truck 0.37 on dog.jpg); the Rust side implements the same filter
  in float, so the two differ by rounding and JPEG decoding alone;
- NanoDet: plain resize to the model's input, BGR, (x - mean) / std; GFL decode (softmax over the
  bins of each side, expectation times stride, from the cell centre (col + 0.5, row + 0.5) * stride);
- YOLO (ultralytics): letterbox (aspect kept, centred, padded with 114), RGB / 255; output
  [1, 4 + K, N] of cx, cy, w, h then K class scores;
- per anchor the best class, a score floor, then greedy per-class NMS at an IoU threshold.
"""

import numpy as np
from PIL import Image

NANODET_MEAN_BGR = np.array([103.53, 116.28, 123.675], dtype=np.float32)
NANODET_STD_BGR = np.array([57.375, 57.12, 58.395], dtype=np.float32)
LETTERBOX_PAD = 114.0


def resize_bilinear(rgb, out_w, out_h):
    """rgb: uint8 [h, w, 3] -> float32 [out_h, out_w, 3], through PIL's BILINEAR resample."""
    h, w = rgb.shape[:2]
    if (w, h) == (out_w, out_h):
        return rgb.astype(np.float32)
    img = Image.fromarray(np.ascontiguousarray(rgb, dtype=np.uint8), "RGB")
    return np.asarray(img.resize((out_w, out_h), Image.BILINEAR)).astype(np.float32)


def nanodet_input(rgb, in_w, in_h):
    r = resize_bilinear(rgb, in_w, in_h)
    bgr = r[:, :, ::-1]
    x = (bgr - NANODET_MEAN_BGR) / NANODET_STD_BGR
    return np.ascontiguousarray(x.transpose(2, 0, 1)[None]).astype(np.float32)


def letterbox_geometry(w, h, in_w, in_h):
    r = min(in_w / w, in_h / h)
    nw, nh = int(np.floor(w * r + 0.5)), int(np.floor(h * r + 0.5))
    left = int(np.floor((in_w - nw) / 2 - 0.1 + 0.5))
    top = int(np.floor((in_h - nh) / 2 - 0.1 + 0.5))
    return r, nw, nh, left, top


def letterbox_input(rgb, in_w, in_h):
    h, w = rgb.shape[:2]
    r, nw, nh, left, top = letterbox_geometry(w, h, in_w, in_h)
    canvas = np.full((in_h, in_w, 3), LETTERBOX_PAD, dtype=np.float32)
    canvas[top:top + nh, left:left + nw] = resize_bilinear(rgb, nw, nh)
    x = canvas / 255.0
    return np.ascontiguousarray(x.transpose(2, 0, 1)[None]).astype(np.float32), (r, left, top)


def iou(a, b):
    ix = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    iy = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = ix * iy
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


def select(boxes, scores, names, floor, nms_iou, w, h):
    """boxes [N, 4] xyxy in original pixels, scores [N, K] -> detections, best first."""
    cls = scores.argmax(axis=1)
    best = scores[np.arange(len(cls)), cls]
    cand = [i for i in np.argsort(-best, kind="stable") if best[i] >= floor]
    kept = []
    for i in cand:
        b = [float(np.clip(boxes[i, 0], 0, w)), float(np.clip(boxes[i, 1], 0, h)),
             float(np.clip(boxes[i, 2], 0, w)), float(np.clip(boxes[i, 3], 0, h))]
        if any(k["class"] == int(cls[i]) and iou(k["bbox_px"], b) > nms_iou for k in kept):
            continue
        kept.append({"class": int(cls[i]), "label": names[int(cls[i])],
                     "score": float(best[i]), "bbox_px": b})
    return kept


def nanodet_decode(outputs, in_w, in_h, w, h, names, floor, nms_iou):
    """outputs: the six arrays in any order; identified by shape."""
    cls_by_n, box_by_n = {}, {}
    for o in outputs:
        n, d = o.shape[1], o.shape[2]
        (box_by_n if d == 44 else cls_by_n)[n] = o[0]
    boxes, scores = [], []
    for n in sorted(cls_by_n, reverse=True):
        for stride in (8, 16, 32, 64):
            gw, gh = -(-in_w // stride), -(-in_h // stride)
            if gw * gh == n:
                break
        else:
            raise ValueError(f"no stride gives {n} anchors")
        reg = box_by_n[n].reshape(n, 4, 11)
        e = np.exp(reg - reg.max(axis=2, keepdims=True))
        p = e / e.sum(axis=2, keepdims=True)
        dist = (p * np.arange(11, dtype=np.float32)).sum(axis=2) * stride
        idx = np.arange(n)
        cx = (idx % gw + 0.5) * stride
        cy = (idx // gw + 0.5) * stride
        b = np.stack([cx - dist[:, 0], cy - dist[:, 1], cx + dist[:, 2], cy + dist[:, 3]], axis=1)
        b = b * np.array([w / in_w, h / in_h, w / in_w, h / in_h])
        boxes.append(b)
        scores.append(cls_by_n[n])
    return select(np.concatenate(boxes), np.concatenate(scores), names, floor, nms_iou, w, h)


def yolo_decode(out, geometry, w, h, names, floor, nms_iou):
    """out: [1, 4 + K, N] (ultralytics); geometry from letterbox_input."""
    r, left, top = geometry
    o = out[0]
    cx, cy, bw, bh = o[0], o[1], o[2], o[3]
    boxes = np.stack([(cx - bw / 2 - left) / r, (cy - bh / 2 - top) / r,
                      (cx + bw / 2 - left) / r, (cy + bh / 2 - top) / r], axis=1)
    return select(boxes, o[4:].T, names, floor, nms_iou, w, h)
