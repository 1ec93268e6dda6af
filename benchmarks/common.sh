# Shell helpers shared by the benchmark scripts (sourced, not run).
now() { date +%s.%N; }
# median of the numbers on stdin, one per line ("nan" when there are none)
median() { sort -g | awk '{a[NR]=$1} END{if (NR == 0) print "nan"; else print (NR%2)?a[(NR+1)/2]:(a[NR/2]+a[NR/2+1])/2}'; }
# a / b with two decimals ("nan" when b is not positive)
ratio() { awk -v a="$1" -v b="$2" 'BEGIN{if (b > 0) printf "%.2f", a / b; else print "nan"}'; }
# vdb_tool's timer line for stage $1 in file $2, in seconds: "WHAT ... completed in 872.3
# milliseconds" or "in 1 second and 439.878 milliseconds (1439.878ms)"
vtsecs() { grep -F "$1" "$2" | head -1 | sed -n 's/.*(\([0-9.]*\)ms).*/\1/p; t; s/.* in \([0-9.]*\) milli.*/\1/p' | awk '{print $1/1000}'; }
