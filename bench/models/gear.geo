SetFactory("OpenCASCADE");
Cylinder(1) = {0,0,0, 0,0,0.6, 1.0, 2*Pi};
For i In {0:9}
  Box(2+i) = {0.9, -0.12, 0, 0.35, 0.24, 0.6};
  Rotate{{0,0,1},{0,0,0}, i*2*Pi/10} { Volume{2+i}; }
EndFor
BooleanUnion{ Volume{1}; Delete; }{ Volume{2:11}; Delete; }
Cylinder(20) = {0,0,-0.1, 0,0,0.8, 0.3, 2*Pi};
BooleanDifference{ Volume{1}; Delete; }{ Volume{20}; Delete; }
