#!/usr/bin/env python3
"""The issue #4 flow driven by the official Python MCP SDK (PyPI `mcp`) instead of the rmcp client.

Usage: sdk_flow.py BINARY SCENE_JSON

Launches `BINARY serve --sim SCENE_JSON` over stdio with `stdio_client` + `ClientSession`, initialises,
checks that exactly the ten tools are listed, then runs the flow of `tests/it/mcp_flow.rs`: ground "chair",
ground "table", nearest chair to the table, drive_to it, ground "chair" again from close by, publish.
The published box is checked against the scene's ground truth, read here from the scene JSON itself:
best 3D IoU with a chair > 0.25 and the robot's final pose within 1.25 m of that chair's footprint.
Every check is printed to stdout; any failure exits non-zero.

Works with the 1.x and 2.x SDK APIs (field names differ: `structuredContent` vs `structured_content`).
"""

from __future__ import annotations

import builtins
import json
import math
import sys
import time
from typing import Any

import anyio
from mcp import ClientSession, StdioServerParameters
from mcp.client.stdio import stdio_client

# The ten tools of issue #4 (`src/mcp/tools.rs` TOOL_NAMES).
EXPECTED_TOOLS = {
    "ground",
    "expand_vocab",
    "verify_present",
    "nearest",
    "farthest",
    "between",
    "drive_to",
    "explore",
    "orbit",
    "publish",
}
# Same thresholds as tests/it/mcp_flow.rs.
MIN_IOU = 0.25
MAX_ARRIVAL_DISTANCE_M = 1.25
# A drive on the simulator runs in simulated time but can take tens of wall seconds on 2 busy cores.
CALL_TIMEOUT_S = 300.0


class CheckFailed(Exception):
    pass


def check(ok: bool, what: str) -> None:
    print(("ok   " if ok else "FAIL ") + what, flush=True)
    if not ok:
        raise CheckFailed(what)


# ---------- yaw-oriented 3D IoU (footprint polygon intersection x height overlap / union) ----------

Point = tuple[float, float]


class Box:
    """An oriented box: centre (m), size (m, along the box's own x/y/z), yaw about +z (rad)."""

    def __init__(self, centre: list[float], size: list[float], yaw_rad: float) -> None:
        self.cx, self.cy, self.cz = (float(v) for v in centre)
        self.sx, self.sy, self.sz = (float(v) for v in size)
        self.yaw_rad = float(yaw_rad)

    def __repr__(self) -> str:
        return (
            f"Box(centre=({self.cx:.3f}, {self.cy:.3f}, {self.cz:.3f}), "
            f"size=({self.sx:.3f}, {self.sy:.3f}, {self.sz:.3f}), yaw={math.degrees(self.yaw_rad):.1f} deg)"
        )

    def footprint(self) -> list[Point]:
        """Corners counter-clockwise."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        hx, hy = self.sx / 2.0, self.sy / 2.0
        local = [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)]
        return [(self.cx + c * x - s * y, self.cy + s * x + c * y) for x, y in local]

    def z_min(self) -> float:
        return self.cz - self.sz / 2.0

    def z_max(self) -> float:
        return self.cz + self.sz / 2.0

    def volume(self) -> float:
        return self.sx * self.sy * self.sz

    def distance_xy(self, x: float, y: float) -> float:
        """Horizontal distance from (x, y) to the footprint; 0 inside."""
        c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        dx, dy = x - self.cx, y - self.cy
        lx, ly = c * dx + s * dy, -s * dx + c * dy
        return math.hypot(max(abs(lx) - self.sx / 2.0, 0.0), max(abs(ly) - self.sy / 2.0, 0.0))


def polygon_area(poly: list[Point]) -> float:
    n = len(poly)
    twice = sum(poly[i][0] * poly[(i + 1) % n][1] - poly[(i + 1) % n][0] * poly[i][1] for i in range(n))
    return abs(twice) / 2.0


def clip_convex(subject: list[Point], clip: list[Point]) -> list[Point]:
    """Sutherland-Hodgman: `subject` clipped by the convex, counter-clockwise polygon `clip`."""

    def inside(p: Point, a: Point, b: Point) -> bool:
        return (b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0]) >= 0.0

    def crossing(p: Point, q: Point, a: Point, b: Point) -> Point:
        # Intersection of segment p-q with the infinite line a-b.
        ex, ey = b[0] - a[0], b[1] - a[1]
        dp = ex * (p[1] - a[1]) - ey * (p[0] - a[0])
        dq = ex * (q[1] - a[1]) - ey * (q[0] - a[0])
        t = dp / (dp - dq)
        return (p[0] + t * (q[0] - p[0]), p[1] + t * (q[1] - p[1]))

    out = subject
    for i in range(len(clip)):
        a, b = clip[i], clip[(i + 1) % len(clip)]
        points, out = out, []
        if not points:
            break
        for j in range(len(points)):
            p, q = points[j - 1], points[j]
            if inside(q, a, b):
                if not inside(p, a, b):
                    out.append(crossing(p, q, a, b))
                out.append(q)
            elif inside(p, a, b):
                out.append(crossing(p, q, a, b))
    return out


def iou_3d(a: Box, b: Box) -> float:
    height = min(a.z_max(), b.z_max()) - max(a.z_min(), b.z_min())
    if height <= 0.0:
        return 0.0
    overlap = clip_convex(a.footprint(), b.footprint())
    inter = (polygon_area(overlap) if len(overlap) >= 3 else 0.0) * height
    union = a.volume() + b.volume() - inter
    return 0.0 if union <= 0.0 else min(max(inter / union, 0.0), 1.0)


def self_test_iou() -> None:
    """The IoU must be right before it can judge the server; same cases as src/geometry/obb.rs."""

    def unit(x: float, y: float, yaw: float) -> Box:
        return Box([x, y, 0.5], [1.0, 1.0, 1.0], yaw)

    check(abs(iou_3d(unit(0, 0, 0.3), unit(0, 0, 0.3)) - 1.0) < 1e-9, "IoU self-test: identical boxes give 1")
    check(iou_3d(unit(0, 0, 0), unit(3, 0, 0)) == 0.0, "IoU self-test: disjoint boxes give 0")
    check(abs(iou_3d(unit(0, 0, 0), unit(0.5, 0, 0)) - 1.0 / 3.0) < 1e-9, "IoU self-test: half shift gives 1/3")
    check(abs(iou_3d(unit(0, 0, 0), unit(0, 0, math.pi / 2)) - 1.0) < 1e-9, "IoU self-test: quarter-turn square gives 1")
    # A unit square turned 45 degrees over itself: the overlap is a regular octagon of side sqrt(2)-1.
    octagon = 2.0 * (1.0 + math.sqrt(2.0)) * (math.sqrt(2.0) - 1.0) ** 2
    want = octagon / (2.0 - octagon)
    got = iou_3d(unit(0, 0, 0), unit(0, 0, math.pi / 4))
    check(abs(got - want) < 1e-9, f"IoU self-test: 45-degree turn gives {want:.6f} (got {got:.6f})")


# ---------- MCP ----------


def structured(result: Any) -> Any:
    """The structured content of a CallToolResult (1.x: structuredContent, 2.x: structured_content)."""
    for name in ("structured_content", "structuredContent"):
        if hasattr(result, name):
            return getattr(result, name)
    return None


def is_error(result: Any) -> bool:
    for name in ("is_error", "isError"):
        if hasattr(result, name):
            return bool(getattr(result, name))
    return False


def candidates(ground: Any, head: str) -> list[str]:
    """Handles of a ground result's candidates whose label ends with `head`, measured ones first."""
    found = [
        (not bool(c.get("measured", False)), str(c.get("handle", "")))
        for c in (ground or {}).get("candidates", [])
        if isinstance(c, dict) and str(c.get("label", "")).endswith(head)
    ]
    found.sort(key=lambda m: m[0])  # stable: the server's order within measured / unmeasured
    return [h for _, h in found]


async def call(session: ClientSession, name: str, arguments: dict[str, Any]) -> Any:
    started = time.monotonic()
    # anyio's deadline rather than the SDK's per-call timeout: that argument is a timedelta in 1.x, float in 2.x.
    with anyio.fail_after(CALL_TIMEOUT_S):
        result = await session.call_tool(name, arguments)
    body = structured(result)
    check(not is_error(result), f"{name}({json.dumps(arguments)}) succeeded in {time.monotonic() - started:.2f} s")
    check(isinstance(body, dict), f"{name} returned structured content")
    return body


async def run(binary: str, scene_path: str, scene: dict[str, Any]) -> None:
    params = StdioServerParameters(command=binary, args=["serve", "--sim", scene_path])
    async with stdio_client(params) as (read, write):
        async with ClientSession(read, write) as session:
            init = await session.initialize()
            version = getattr(init, "protocol_version", None) or getattr(init, "protocolVersion", None)
            info = getattr(init, "server_info", None) or getattr(init, "serverInfo", None)
            print(f"info negotiated protocol version {version}; server {getattr(info, 'name', '?')} "
                  f"{getattr(info, 'version', '?')}", flush=True)
            check(bool(version), "initialize returned a protocol version")

            tools = (await session.list_tools()).tools
            names = sorted(t.name for t in tools)
            check(set(names) == EXPECTED_TOOLS and len(names) == len(EXPECTED_TOOLS),
                  f"tools/list gives exactly the ten tools: {names}")
            for t in tools:
                schema = getattr(t, "output_schema", None) or getattr(t, "outputSchema", None)
                check(schema is not None, f"tool {t.name} has an output schema")

            chairs = await call(session, "ground", {"phrase": "chair"})
            tables = await call(session, "ground", {"phrase": "table"})
            chair_handles = candidates(chairs, "chair")
            table_handles = candidates(tables, "table")
            check(len(chair_handles) > 0, f"ground 'chair' gives chair candidates: {chair_handles}")
            check(len(table_handles) > 0, f"ground 'table' gives table candidates: {table_handles}")
            nearest = await call(session, "nearest", {"candidates": chair_handles, "anchor": table_handles[0]})
            answer = nearest.get("handle")
            check(isinstance(answer, str) and answer in chair_handles, f"nearest picks a chair candidate: {answer}")

            drive = await call(session, "drive_to", {"handle": answer})
            check(drive.get("status") == "arrived", f"drive_to status is 'arrived' (got {drive.get('status')!r})")
            # From close by, look again: the record's box is refitted over every view so far.
            await call(session, "ground", {"phrase": "chair"})
            publish = await call(session, "publish", {"handles": [answer]})

            b = publish.get("box")
            check(isinstance(b, dict) and "centre" in b and "size" in b and "yaw_deg" in b,
                  f"publish returned a box: {b}")
            published = Box(b["centre"], b["size"], math.radians(float(b["yaw_deg"])))
            truth = [
                (iou_3d(published, Box(o["centre"], o["size"], o.get("heading_rad", 0.0))), o)
                for o in scene.get("objects", [])
                if o.get("label") == "chair"
            ]
            check(len(truth) > 0, f"the scene has {len(truth)} ground-truth chairs")
            best_iou, best = max(truth, key=lambda t: t[0])
            best_box = Box(best["centre"], best["size"], best.get("heading_rad", 0.0))
            print(f"info published {published}", flush=True)
            print(f"info best ground-truth chair id {best.get('id')} {best_box}", flush=True)
            check(best_iou > MIN_IOU, f"IoU {best_iou:.3f} with chair {best.get('id')} > {MIN_IOU}")
            pose = drive.get("pose") or {}
            x, y = float(pose.get("x", math.nan)), float(pose.get("y", math.nan))
            d = best_box.distance_xy(x, y)
            check(d <= MAX_ARRIVAL_DISTANCE_M,
                  f"robot ended at ({x:.2f}, {y:.2f}), {d:.3f} m from chair {best.get('id')} <= {MAX_ARRIVAL_DISTANCE_M} m")


def leaves(e: BaseException) -> list[BaseException]:
    """The innermost exceptions of (nested) exception groups: anyio task groups wrap what a check raised."""
    groups = getattr(builtins, "BaseExceptionGroup", ())  # Python 3.11+; older anyio raises plain errors
    if groups and isinstance(e, groups):
        return [leaf for inner in e.exceptions for leaf in leaves(inner)]
    return [e]


def main(argv: list[str]) -> int:
    if len(argv) != 3:
        print(f"usage: {argv[0]} BINARY SCENE_JSON", file=sys.stderr)
        return 2
    binary, scene_path = argv[1], argv[2]
    try:
        with open(scene_path, encoding="utf-8") as f:
            scene = json.load(f)
    except (OSError, ValueError) as e:
        print(f"cannot read scene {scene_path}: {e}", file=sys.stderr)
        return 2
    try:
        from importlib.metadata import version

        print(f"info python mcp SDK {version('mcp')}", flush=True)
    except Exception:  # noqa: BLE001 - the version line is informative only
        pass
    started = time.monotonic()
    try:
        self_test_iou()
        anyio.run(run, binary, scene_path, scene)
    except Exception as e:  # noqa: BLE001 - any check, SDK or transport error fails the run, with its cause
        for leaf in leaves(e):
            if isinstance(leaf, CheckFailed):
                print(f"FAILED: {leaf}", flush=True)
            else:
                print(f"FAILED: {type(leaf).__name__}: {leaf!r}", flush=True)
        return 1
    print(f"PASSED in {time.monotonic() - started:.1f} s", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
