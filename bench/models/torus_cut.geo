SetFactory("OpenCASCADE");
Torus(1) = {0,0,0, 1.0, 0.35, 2*Pi};
Box(2) = {0,0,-1, 2,2,2};
BooleanDifference{ Volume{1}; Delete; }{ Volume{2}; Delete; }
