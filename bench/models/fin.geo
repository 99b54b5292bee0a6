SetFactory("OpenCASCADE");
Box(1) = {0,0,0, 2,2,0.4};
Box(2) = {0.95,0,0.4, 0.08,2,1.0};
BooleanUnion{ Volume{1}; Delete; }{ Volume{2}; Delete; }
