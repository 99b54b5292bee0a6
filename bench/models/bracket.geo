SetFactory("OpenCASCADE");
Box(1) = {0,0,0, 3,1,0.3};
Box(2) = {0,0,0, 0.3,1,2};
BooleanUnion{ Volume{1}; Delete; }{ Volume{2}; Delete; }
Cylinder(3) = {2.2,0.5,-0.1, 0,0,0.5, 0.25, 2*Pi};
Cylinder(4) = {-0.1,0.5,1.4, 0.5,0,0, 0.2, 2*Pi};
BooleanDifference{ Volume{1}; Delete; }{ Volume{3,4}; Delete; }
