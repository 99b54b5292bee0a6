SetFactory("OpenCASCADE");
Box(1) = {0,0,0, 2,2,1};
Box(2) = {0.96,-0.1,0.3, 0.08,2.2,1};
BooleanDifference{ Volume{1}; Delete; }{ Volume{2}; Delete; }
