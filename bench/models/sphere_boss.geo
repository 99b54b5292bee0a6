SetFactory("OpenCASCADE");
Sphere(1) = {0,0,0, 1.0};
Cylinder(2) = {0,0,0.5, 0,0,1.0, 0.3, 2*Pi};
BooleanUnion{ Volume{1}; Delete; }{ Volume{2}; Delete; }
