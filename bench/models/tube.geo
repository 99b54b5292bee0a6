SetFactory("OpenCASCADE");
Cylinder(1) = {0,0,0, 0,0,3, 1.0, 2*Pi};
Cylinder(2) = {0,0,-0.1, 0,0,3.2, 0.9, 2*Pi};
BooleanDifference{ Volume{1}; Delete; }{ Volume{2}; Delete; }
