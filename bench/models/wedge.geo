SetFactory("OpenCASCADE");
Wedge(1) = {0,0,0, 2,1,1, 0.2};
