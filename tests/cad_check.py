"""A CAD kernel that is not planrun's, for tests/geometry.rs: OpenCascade
through CadQuery.

    cad_check.py make WIDTH_MM 'OUT.step|TAIL_MM|L,ALPHA,BETA;...' ...
        for each tape, folds a flat strip of the width along each bending line with the
        kernel's own rotations (docs/geometry.md: bend k turns everything
        beyond its line about -d by beta, d = (-sin a, cos a, 0) in the flat
        strip; applied from the last bend to the first, each about its line
        in the flat strip) and writes the sheet of planar faces as STEP.
    cad_check.py check IN.step ...
        reads each STEP file and prints {"valid", "faces", "shells", "area"}
        as one JSON line.

Several files a call: importing OpenCascade takes seconds.
"""

import json
import math
import sys

import cadquery as cq


def make(out, width, tail, bends):
    w = float(width)
    cuts = [(0.0, 0.0)]  # (x at y=-w/2, x at y=+w/2) of each cut, flat
    s = 0.0
    lines = []
    for l, a, _ in bends:
        s += l
        t = math.tan(math.radians(a)) * w / 2
        cuts.append((s + t, s - t))
        lines.append((s, a))
    end = s + float(tail)
    cuts.append((end, end))
    faces = []
    for k in range(len(cuts) - 1):
        (a_lo, a_hi), (b_lo, b_hi) = cuts[k], cuts[k + 1]
        pts = [(a_lo, -w / 2, 0), (b_lo, -w / 2, 0), (b_hi, w / 2, 0), (a_hi, w / 2, 0)]
        faces.append(cq.Face.makeFromWires(cq.Wire.makePolygon(pts, close=True)))
    # The folds, innermost first: bend k turns faces k.. about its flat line.
    for k in range(len(bends) - 1, -1, -1):
        s, a = lines[k]
        beta = bends[k][2]
        d = (-math.sin(math.radians(a)), math.cos(math.radians(a)), 0.0)
        start = cq.Vector(s, 0, 0)
        axis_end = start - cq.Vector(*d)  # the axis runs along -d
        for j in range(k + 1, len(faces)):
            faces[j] = faces[j].rotate(start, axis_end, beta)
    shell = cq.Shell.makeShell(faces)
    cq.exporters.export(cq.Workplane().add(shell), out, exportType="STEP")


def check(path):
    shape = cq.importers.importStep(path).val()
    shells = shape.Shells()
    print(json.dumps({
        "valid": bool(shape.isValid()),
        "faces": len(shape.Faces()),
        "shells": len(shells),
        "area": sum(f.Area() for f in shape.Faces()),
    }))


if __name__ == "__main__":
    if sys.argv[1] == "make":
        for spec in sys.argv[3:]:
            out, tail, bends = spec.split("|")
            bends = [tuple(float(x) for x in b.split(",")) for b in bends.split(";") if b]
            make(out, sys.argv[2], tail, bends)
    else:
        for path in sys.argv[2:]:
            check(path)
