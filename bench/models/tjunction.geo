SetFactory("OpenCASCADE");
Box(1) = {0,0,0, 3,1,1};
Box(2) = {1,0.25,1, 1,0.5,1.5};
Box(3) = {1.2,-0.5,0.2, 0.6,2,0.6};
BooleanUnion{ Volume{1}; Delete; }{ Volume{2,3}; Delete; }
