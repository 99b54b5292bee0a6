#!/usr/bin/env python3
"""Writes cube41_bin.msh and cube22_bin.msh: the cube of cube41.msh / cube22.msh in binary
MSH, packed here with struct so that the reader is tested against a writer that is not
ours. Run from tests/data: python3 make_binary.py"""
import struct

# node tag -> coordinates (tag 10*k is cube corner k)
nodes = [(10, (0, 0, 0)), (80, (0, 1, 1)), (70, (1, 1, 1)), (60, (1, 0, 1)),
         (50, (0, 0, 1)), (40, (0, 1, 0)), (30, (1, 1, 0)), (20, (1, 0, 0))]
quads = [(1, [10, 40, 30, 20]), (1, [50, 60, 70, 80]), (2, [10, 20, 60, 50]),
         (2, [30, 40, 80, 70]), (2, [10, 50, 80, 40]), (2, [20, 30, 70, 60])]

def msh41():
    b = b"$MeshFormat\n4.1 1 8\n" + struct.pack("<i", 1) + b"\n$EndMeshFormat\n"
    b += b'$PhysicalNames\n2\n2 5 "walls"\n2 6 "sides"\n$EndPhysicalNames\n'
    b += b"$Entities\n" + struct.pack("<4Q", 0, 0, 2, 0)
    for tag, phys in ((1, 5), (2, 6)):
        b += struct.pack("<i6dQiQ", tag, 0, 0, 0, 1, 1, 1, 1, phys, 0)
    b += b"\n$EndEntities\n"
    b += b"$Nodes\n" + struct.pack("<4Q", 1, 8, 10, 80)
    b += struct.pack("<iiiQ", 2, 1, 0, 8)
    b += b"".join(struct.pack("<Q", t) for t, _ in nodes)
    b += b"".join(struct.pack("<3d", *x) for _, x in nodes)
    b += b"\n$EndNodes\n"
    b += b"$Elements\n" + struct.pack("<4Q", 3, 7, 1, 7)
    b += struct.pack("<iiiQ", 0, 1, 15, 1) + struct.pack("<QQ", 7, 10)
    for ent in (1, 2):
        block = [(i + 1, q) for i, (e, q) in enumerate(quads) if e == ent]
        b += struct.pack("<iiiQ", 2, ent, 3, len(block))
        for tag, q in block:
            b += struct.pack("<5Q", tag, *q)
    b += b"\n$EndElements\n"
    return b

def msh22():
    b = b"$MeshFormat\n2.2 1 8\n" + struct.pack("<i", 1) + b"\n$EndMeshFormat\n"
    b += b'$PhysicalNames\n1\n2 5 "walls"\n$EndPhysicalNames\n'
    b += b"$Nodes\n8\n" + b"".join(struct.pack("<i3d", t, *x) for t, x in nodes)
    b += b"\n$EndNodes\n$Elements\n7\n"
    b += struct.pack("<3i", 15, 1, 2) + struct.pack("<4i", 7, 0, 1, 10)
    b += struct.pack("<3i", 3, 6, 2)
    for i, (e, q) in enumerate(quads):
        b += struct.pack("<7i", i + 1, 5 if e == 1 else 6, e, *q)
    b += b"\n$EndElements\n"
    return b

open("cube41_bin.msh", "wb").write(msh41())
open("cube22_bin.msh", "wb").write(msh22())
