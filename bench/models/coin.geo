SetFactory("OpenCASCADE");
Cylinder(1) = {0,0,0, 0,0,0.03, 1.0, 2*Pi};
