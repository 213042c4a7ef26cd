/* Meta-test fixture (static_analysis.clang_tidy_file_scoped_*): a reserved identifier, like the
 * startup files' linker symbols. Not built; only analysed. */
extern unsigned int __mrobs_fixture_symbol;

unsigned int mrobs_fixture_read(void)
{
    return __mrobs_fixture_symbol;
}
