/* Deliberately badly formatted (meta-test static_analysis.format_check_detects_bad_style). */
int mrobs_fixture_add(int a,int b){ return a+b; }
