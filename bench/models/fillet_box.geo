SetFactory("OpenCASCADE");
Box(1) = {0,0,0, 2,1.5,1};
Fillet{1}{1,2,3,4,5,6,7,8,9,10,11,12}{0.2}
