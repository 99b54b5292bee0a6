SetFactory("OpenCASCADE");
For i In {0:5}
  Point(i+1) = {Cos(i*Pi/3), Sin(i*Pi/3), 0};
EndFor
For i In {0:5}
  Line(i+1) = {i+1, (i+1)%6+1};
EndFor
Curve Loop(1) = {1:6};
Plane Surface(1) = {1};
Extrude {0,0,0.5} { Surface{1}; }
Cylinder(10) = {0,0,-0.1, 0,0,0.7, 0.45, 2*Pi};
BooleanDifference{ Volume{1}; Delete; }{ Volume{10}; Delete; }
Sphere(11) = {0,0,0.25, 1.05};
BooleanIntersection{ Volume{1}; Delete; }{ Volume{11}; Delete; }
