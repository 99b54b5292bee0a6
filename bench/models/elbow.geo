SetFactory("OpenCASCADE");
Torus(1) = {0,0,0, 1.5, 0.4, Pi/2};
Cylinder(2) = {1.5,0,0, 0,-1,0, 0.4, 2*Pi};
Cylinder(3) = {0,1.5,0, -1,0,0, 0.4, 2*Pi};
BooleanUnion{ Volume{1}; Delete; }{ Volume{2,3}; Delete; }
