SetFactory("OpenCASCADE");
Box(1) = {0,0,0, 3,3,0.3};
k = 2;
For i In {0:3}
For j In {0:3}
  Cylinder(k) = {0.45+0.7*i, 0.45+0.7*j, -0.1, 0,0,0.5, 0.15, 2*Pi};
  k = k + 1;
EndFor
EndFor
BooleanDifference{ Volume{1}; Delete; }{ Volume{2:k-1}; Delete; }
