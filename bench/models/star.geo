SetFactory("OpenCASCADE");
n = 5;
For i In {0:2*n-1}
  r = (i % 2 == 0) ? 1.0 : 0.4;
  Point(i+1) = {r*Cos(i*Pi/n), r*Sin(i*Pi/n), 0};
EndFor
For i In {0:2*n-1}
  Line(i+1) = {i+1, (i+1)%(2*n)+1};
EndFor
Curve Loop(1) = {1:2*n};
Plane Surface(1) = {1};
Extrude {0,0,0.4} { Surface{1}; }
