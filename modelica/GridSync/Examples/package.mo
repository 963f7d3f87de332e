within GridSync;
package Examples "User converters written as block diagrams with GridSync.Blocks"
end Examples;
