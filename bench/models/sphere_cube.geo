SetFactory("OpenCASCADE");
Sphere(1) = {0,0,0, 1.0};
Box(2) = {0.3,0.3,0.3, 1,1,1};
BooleanDifference{ Volume{1}; Delete; }{ Volume{2}; Delete; }
